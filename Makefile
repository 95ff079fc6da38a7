# The two Quickstart commands: `make demo` (the main job) and `make test` (the suite).
# Both build ./.venv first.  TORCH pins the CPU build of torch that lies on this
# project's machines (pip finds it on disk); elsewhere run `make TORCH=torch ...`
# or pick the build you want.  The package itself depends on plain `torch`.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
TORCH ?= torch==2.13.0

.PHONY: install demo tour test bench lint clean

install: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml Makefile
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet "$(TORCH)"
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $@

demo: install
	$(BIN)/locfac study --preset quick --out study-quick

tour: install
	$(BIN)/locfac envs tour --out tour

# Two workers, one thread each: the suite fits CI's 2 cores in about half the time of one
# worker, and one OpenMP thread per worker keeps them from spinning against each other.
test: install
	OMP_NUM_THREADS=1 $(BIN)/python -m pytest -q -n 2 --dist worksteal

bench: install
	$(BIN)/python -m benchmarks.env_throughput

lint: install
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

clean:
	rm -rf $(VENV) tour study-quick
