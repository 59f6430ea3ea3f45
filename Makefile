# Two commands on a fresh machine: `make demo` and `make test`.
# Each bootstraps .venv from this project's own files (pyproject + constraints).

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test venv bake assets pictures clean

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade "pip>=24"
	PIP_CONSTRAINT=$(CURDIR)/constraints.txt $(BIN)/pip install --quiet -c constraints.txt -e '.[all]'
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/penumbra bake assets_src --out assets_built
	$(BIN)/penumbra inspect assets_built/demo.pack
	$(BIN)/penumbra demo assets_built/demo.pack --out out/demo

test: $(STAMP)
	$(BIN)/python -m pytest

bake: $(STAMP)
	$(BIN)/penumbra bake assets_src --out assets_built

# Regenerates the committed demo sources bit for bit (see assets_src/generate.py).
assets: $(STAMP)
	$(BIN)/python assets_src/generate.py

# The README's pictures (docs/images): the demo's main view, the four-textures view and the
# plots of a short bench run (runtime/plots.py). tests/test_pictures.py runs it tiny, into a temp dir.
PICTURES_PACK ?= assets_built/demo.pack
PICTURES_OUT  ?= docs/images
PICTURES_SIZE ?= 960x540
BENCH_SIZE    ?= 320x180
pictures: $(STAMP)
	test -f $(PICTURES_PACK) || $(BIN)/penumbra bake assets_src --out $(dir $(PICTURES_PACK))
	$(BIN)/python -m runtime.plots $(PICTURES_PACK) --out $(PICTURES_OUT) --size $(PICTURES_SIZE) --bench-size $(BENCH_SIZE)

clean:
	rm -rf assets_built build *.egg-info
