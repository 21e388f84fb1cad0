# TactiSkill: `make run` (main job on the embedded synthetic data) and `make test`.
# Both create .venv on first use. GPU users pick their torch build, e.g.
#   make run TORCH_SPEC="torch==2.13.0" TORCH_INDEX="<your PyTorch CUDA wheel index URL>"
PYTHON ?= python3.11
VENV ?= .venv
TORCH_SPEC ?= torch==2.13.0
TORCH_INDEX ?=
ARGS ?=
PYTEST_ARGS ?=
export MUJOCO_GL ?= egl
# pip installs without compiling bytecode (it would compile all ~15k files of the dependencies, about a
# minute on one core) and Python writes it on first import instead, for the ~3.6k modules the project
# loads (about 20 s once); so the make targets let Python write bytecode even where the shell says not to
unexport PYTHONDONTWRITEBYTECODE

BIN := $(VENV)/bin
STAMP := $(VENV)/.tactiskill-installed

.PHONY: install install-gpu run test test-fast bench clean-venv

install: $(STAMP)

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null || { echo "error: $(PYTHON) not found (set PYTHON=...)"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --no-compile --upgrade pip
	$(BIN)/python -m pip install -q --no-compile "$(TORCH_SPEC)" $(if $(TORCH_INDEX),--index-url $(TORCH_INDEX),)
	$(BIN)/python -m pip install -q --no-compile -e ".[dev]"
	@touch $@

# MuJoCo Warp (env.backend=warp, its CPU device in the tests): downloaded from PyPI; offline, its tests skip
GPU_STAMP := $(VENV)/.tactiskill-gpu
install-gpu: $(GPU_STAMP)

$(GPU_STAMP): $(STAMP)
	$(BIN)/python -m pip install -q --no-compile -e ".[dev,gpu]" && touch $@ || \
		echo "warning: MuJoCo Warp could not be installed; the env.backend=warp tests will skip"

# the install's seconds go to the run, which prints them with its other phases at its end
run:
	@t0=$$(date +%s); $(MAKE) --no-print-directory install && \
		TACTISKILL_INSTALL_S=$$(( $$(date +%s) - t0 )) $(BIN)/python -m tactiskill $(ARGS)

# pytest exits 5 when it collects no test; that is not a failure of the suite's code.
test: install install-gpu
	$(BIN)/python -m pytest -q $(PYTEST_ARGS); rc=$$?; if [ $$rc -eq 5 ]; then echo "no tests collected"; exit 0; fi; exit $$rc

# the fast lane: everything but the subprocess trainings and sweeps (marked slow)
test-fast: install
	$(BIN)/python -m pytest -q -m "not slow" $(PYTEST_ARGS); rc=$$?; if [ $$rc -eq 5 ]; then echo "no tests collected"; exit 0; fi; exit $$rc

bench: install
	$(BIN)/python benchmarks/physics.py

clean-venv:
	rm -rf $(VENV)
