# Set-up is part of every target: a fresh clone needs only `make demo` or `make test`.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo figures scenes test test-core bench build clean

$(STAMP): requirements.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.txt
	touch $(STAMP)

# The main job: the core demo picture, then a sample scene built, played and rendered in Blender.
demo: $(STAMP)
	$(PY) -m complex_deform.demo --out out
	$(PY) sample_scenes/play.py --out out --scene figure

# The docs' figures (docs/images/*.png), pure NumPy.
figures: $(STAMP)
	$(PY) tools/render_figures.py --out docs/images

# Every sample .blend in out/scenes.
scenes: $(STAMP)
	$(PY) sample_scenes/build.py --out out/scenes

test: $(STAMP)
	$(PY) -m pytest -q tests

test-core: $(STAMP)
	$(PY) -m pytest -q tests/core

bench: $(STAMP)
	$(PY) -m benchmarks.bench_core

build: $(STAMP)
	$(PY) tools/build_extension.py --out dist

clean:
	rm -rf $(VENV) out dist build .pytest_cache
