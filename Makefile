# piezoancf — every target sets itself up from scratch (a venv in .venv, the C kernels).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.piezoancf-installed
GENERATED := $(wildcard generated/*.c generated/*.h generated/*.py)
PYTEST_ARGS ?=
# processes the test suite runs on (pytest-xdist; 0: in this process)
TEST_WORKERS ?= 2
# extras installed with the package; CI adds "fast" so the PARDISO path is tested too
EXTRAS ?= codegen,dev

.PHONY: all demo test codegen codegen-check build bench bench-peers paper lint docs gallery clean

all: test

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip "setuptools>=77" wheel cffi

# Editable install with the codegen and dev extras (EXTRAS); compiles generated/*.c (cffi).
$(STAMP): $(BIN)/python pyproject.toml setup.py runtime/_build.py $(GENERATED)
	$(BIN)/python -m pip install -q --no-build-isolation -e ".[$(EXTRAS)]"
	@$(BIN)/python -c "from piezoancf.fem.kernels import load_backend as b; print('piezoancf kernels:', b().reason)"
	@touch $(STAMP)

build: $(STAMP)

demo: $(STAMP)
	$(BIN)/piezoancf run paper-4.1 --out results/paper-4.1

# mypy checks the public API modules (the rest of the runtime is typed but not yet mypy-clean)
PUBLIC_API := runtime/__init__.py runtime/scene/model.py runtime/io/results.py

test: $(STAMP)
	$(BIN)/ruff check codegen runtime tools tests bench
	$(BIN)/mypy --follow-imports=silent --ignore-missing-imports $(PUBLIC_API)
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) $(PYTEST_ARGS)

# Regenerate generated/ (byte-identical when codegen/ did not change), then rebuild the C.
# codegen runs as the top-level package "codegen" (PYTHONPATH=.): it never imports the
# runtime, whose import may need what this very run generates (a new catalog entry).
codegen: $(STAMP)
	PYTHONHASHSEED=0 PYTHONPATH=. $(BIN)/python -m codegen
	$(BIN)/python -m pip install -q --no-build-isolation --no-deps -e .
	@touch $(STAMP)

codegen-check: $(STAMP)
	rm -rf $(VENV)/codegen-check && mkdir -p $(VENV)/codegen-check
	PYTHONHASHSEED=0 PYTHONPATH=. $(BIN)/python -m codegen --out $(VENV)/codegen-check
	diff -r -x __pycache__ generated $(VENV)/codegen-check && echo "generated/ is up to date"

bench: $(STAMP)
	mkdir -p results/bench
	$(BIN)/piezoancf bench all --codegen --json results/bench/kernels.json --plot docs/scaling.png

# piezoancf against Exudyn (optional extra "peers"): results/bench/peers.json, docs/peers.md
bench-peers: $(STAMP)
	$(BIN)/python -m pip install -q --no-build-isolation -e ".[peers,fast]"
	mkdir -p results/bench
	$(BIN)/python bench/peers/run_peers.py --json results/bench/peers.json --md docs/peers.md

paper: $(STAMP)
	$(BIN)/piezoancf paper --out results/paper

lint: $(STAMP)
	$(BIN)/ruff check codegen runtime tools tests bench

# docs/scenes.md from the scene schema and the command line (tests/test_docs.py checks it)
docs: $(STAMP)
	$(BIN)/python -m piezoancf.tools.scene_reference

# docs/gallery/*.png: every packaged scene's figure (docs/gallery.md)
gallery: $(STAMP)
	$(BIN)/python -m piezoancf.tools.gallery --out docs/gallery

clean:
	rm -rf $(VENV) build *.egg-info results runtime/_kernels*.so runtime/_kernels.c
