# Set-up is part of every target: a fresh clone needs only `make demo` or `make test`.
#
# Each Blender version has its own venv with the Python and NumPy it ships:
# the newest (5.3: Python 3.13, NumPy 2) is the default, in .venv; the LTS
# lines CI also runs (Python 3.11, NumPy 1.26) are in .venv-4.2 and .venv-4.5.
NEWEST := 5.3
LTS := 4.2 4.5
# pyenv's python3.13 shim answers only with PYENV_VERSION set: ask pyenv for the interpreter itself.
PYTHON_3.13 ?= $(or $(wildcard $(shell pyenv prefix 3.13.0 2>/dev/null)/bin/python3.13),python3.13)
PYTHON_3.11 ?= python3.11

venv_for = $(if $(filter $(NEWEST),$(1)),.venv,.venv-$(1))
python_for = $(if $(filter $(NEWEST),$(1)),$(PYTHON_3.13),$(PYTHON_3.11))
PY := .venv/bin/python
STAMP := .venv/.installed
# The one extension zip every version installs (built with the newest Blender's CLI).
ZIP := dist/complex_deform-$(shell sed -n 's/^__version__ = "\(.*\)"/\1/p' complex_deform/__init__.py).zip

.PHONY: demo figures scenes test test-quick test-core $(addprefix test-,$(LTS)) fuzz bench build clean

define venv_rule
$(call venv_for,$(1))/.installed: requirements/blender-$(1).txt
	rm -rf $(call venv_for,$(1))
	$(call python_for,$(1)) -m venv $(call venv_for,$(1))
	$(call venv_for,$(1))/bin/python -m pip install --quiet --upgrade pip
	$(call venv_for,$(1))/bin/python -m pip install --quiet -r $$<
	touch $$@
endef
$(foreach version,$(NEWEST) $(LTS),$(eval $(call venv_rule,$(version))))

# The main job: the core demo picture, then a sample scene built, played and rendered in Blender.
demo: $(STAMP)
	$(PY) -m complex_deform.demo --out out
	$(PY) sample_scenes/play.py --out out --scene figure

# The README's test command, what .ci/run runs: the whole suite on the newest Blender, then on
# each LTS line the core tests (NumPy 1.26), the Blender tests with the same zip, and the main job.
test: test-quick $(addprefix test-,$(LTS))

# Day-to-day: the whole suite on the newest Blender only.
test-quick: $(STAMP)
	$(PY) -m pytest -q tests

$(addprefix test-,$(LTS)): test-%: .venv-%/.installed build
	.venv-$*/bin/python -m pytest -q -p no:cacheprovider tests/core
	COMPLEX_DEFORM_ZIP=$(abspath $(ZIP)) .venv-$*/bin/python -m pytest -q -p no:cacheprovider tests/blender
	.venv-$*/bin/python -m complex_deform.demo --out out/blender-$*
	.venv-$*/bin/python sample_scenes/play.py --out out/blender-$* --scene figure

test-core: $(STAMP)
	$(PY) -m pytest -q tests/core

# The docs' figures (docs/images/*.png), pure NumPy.
figures: $(STAMP)
	$(PY) tools/render_figures.py --out docs/images

# Every sample .blend in out/scenes.
scenes: $(STAMP)
	$(PY) sample_scenes/build.py --out out/scenes

# The fuzz suite at full size (tests/ runs a few hundred cases): a table of failures by kind.
fuzz: $(STAMP)
	$(PY) tools/fuzz.py --cases 10000 --jobs $(or $(JOBS),2)

bench: $(STAMP)
	$(PY) -m benchmarks.bench_core

build: $(STAMP)
	$(PY) tools/build_extension.py --out dist

clean:
	rm -rf .venv $(foreach version,$(LTS),.venv-$(version)) out dist build .pytest_cache
