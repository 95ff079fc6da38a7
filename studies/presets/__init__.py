"""Study presets: YAML files over :class:`studies.study_config.StudyConfig` (``locfac study --preset NAME``)."""

from pathlib import Path

PRESETS = Path(__file__).parent


def preset_names() -> list[str]:
    return sorted(p.stem for p in PRESETS.glob("*.yaml"))
