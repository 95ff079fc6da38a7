"""Environments that are not built in, by name, on every command and in study configs.

``vmas/SCENARIO``
    a VMAS scenario (``locfacmac.envs.vmas_env``), its keyword arguments as env settings;
``pettingzoo/MODULE.ENV``
    the module that holds a PettingZoo ``parallel_env`` factory, e.g.
    ``pettingzoo/mpe2.simple_spread_v4`` (``locfacmac.envs.parallel_copies``);
``package.module:factory``
    a user's own ``VecEnv`` subclass or factory, Python's entry-point syntax;
a plugin's name
    an entry of the ``locfacmac.envs`` entry-point group of an installed package, whose
    value is a ``package.module:factory`` as above.

A factory is called as ``factory(num_envs=B, seed=S, device=D, autoreset_mode=M,
**settings)`` and must return a :class:`~locfacmac.envs.base.VecEnv`; a ``VecEnv``
subclass whose constructor takes those keywords is one.  It may carry ``train_defaults``
and ``discover_defaults`` mappings (as the built-in envs do) and a ``reference_policy``
(``env -> policy``).

Names, not objects, travel to worker processes (the local backend's children, Ray's
workers): every process resolves a name the same way, so nothing has to be registered
by hand in each of them.  The current directory is searched for a factory's module, as
``python -m`` would.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from importlib import metadata
from typing import Any

from groundwork.errors import InvalidInput
from locfacmac.envs.adapting import external_entry, import_module

PLUGIN_GROUP = "locfacmac.envs"
FORMS = "vmas/SCENARIO, pettingzoo/MODULE.ENV or package.module:factory"


def plugins() -> dict[str, str]:
    """Env names that installed packages add (``name -> package.module:factory``)."""
    return {entry.name: entry.value for entry in metadata.entry_points(group=PLUGIN_GROUP)}


def load_factory(target: str, owner: str) -> Callable[..., Any]:
    """The object ``package.module:factory`` names."""
    module_name, _, attribute = target.partition(":")
    if not module_name or not attribute:
        raise InvalidInput(f"environment {owner!r}: expected package.module:factory, got {target!r}")
    module = import_module(module_name, owner, "is it installed, or in the current directory?")
    found: Any = module
    for part in attribute.split("."):
        found = getattr(found, part, None)
        if found is None:
            raise InvalidInput(f"environment {owner!r}: module {module_name!r} has no {attribute!r}")
    if not callable(found):
        raise InvalidInput(f"environment {owner!r}: {target} is a {type(found).__name__}, not a factory")
    return found


def factory_spec(name: str, target: str) -> Any:
    factory = load_factory(target, name)
    return external_entry(
        name,
        factory,
        target,
        factory.__doc__,
        f"a user's environment ({target})",
        train_defaults=dict(getattr(factory, "train_defaults", {}) or {}),
        discover_defaults=dict(getattr(factory, "discover_defaults", {}) or {}),
        reference=getattr(factory, "reference_policy", None),
    )


@cache
def external_spec(name: str) -> Any:
    """The registry entry of an env that is not built in (see the module docstring)."""
    if name.startswith("vmas/"):
        from locfacmac.envs.vmas_env import vmas_spec

        return vmas_spec(name)
    if name.startswith("pettingzoo/"):
        from locfacmac.envs.parallel_copies import pettingzoo_spec

        return pettingzoo_spec(name)
    if ":" in name:
        return factory_spec(name, name)
    found = plugins()
    if name in found:
        return factory_spec(name, found[name])
    return None


def installed_version(package: str) -> str | None:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return None


def external_envs_text() -> str:
    """What ``locfac envs list`` says about the envs that are not built in."""
    lines = ["not built in (--env NAME, --env-arg for its settings):"]
    for prefix, package, example in (
        ("vmas/SCENARIO", "vmas", "vmas/navigation"),
        ("pettingzoo/MODULE.ENV", "pettingzoo", "pettingzoo/mpe2.simple_spread_v4"),
    ):
        version = installed_version(package)
        state = (
            f"{package} {version} installed"
            if version
            else f"not installed: pip install 'locfacmac[{package}]'"
        )
        lines.append(f"  {prefix}: e.g. {example} ({state})")
    lines.append(
        "  package.module:factory: your own VecEnv subclass or factory (README, 'Your own environment')"
    )
    for name, target in plugins().items():
        lines.append(f"  {name}: plugin, {target}")
    return "\n".join(lines)
