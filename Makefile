# Set-up and entry points. `make setup` is idempotent: it installs the Debian
# packages the workbench needs when they are missing (as root; otherwise it
# prints the apt-get command to run), makes .venv from the system interpreter
# with --system-site-packages, and installs the project with its test extras (pytest and hypothesis from Debian, ruff from PyPI).

SYSTEM_PYTHON := /usr/bin/python3
VENV := .venv
PY := $(VENV)/bin/python
DEBS := python3-dolfinx-real python3-gmsh python3-petsc4py-real \
        python3-slepc4py-real python3-mpi4py python3-h5py python3-matplotlib \
        python3-scipy python3-pytest python3-hypothesis python3-tomli-w python3-jsonschema python3-venv python3-pip \
        libopenblas0-pthread openmpi-bin
VIZ_DEBS := paraview python3-paraview python3-imageio xvfb xauth
SCENE ?= runs/collapse.toml
# MPI ranks of `make run`: the machine's cores, at most 4 (the shipped scenes are 10-20 thousand DOFs; more
# ranks than that add communication, not speed). RANKS=1 runs serially; the answers are the same.
RANKS ?= $(shell n=$$(nproc 2>/dev/null || echo 1); [ $$n -gt 4 ] && n=4; echo $$n)
PYTEST_ARGS ?=

export OMPI_ALLOW_RUN_AS_ROOT := 1
export OMPI_ALLOW_RUN_AS_ROOT_CONFIRM := 1
export OMPI_MCA_rmaps_base_oversubscribe := 1

.PHONY: setup setup-viz debs run lint test test-full test-hard bench bench-baseline docs accuracy-docs verification pictures clean

setup: debs $(VENV)/.installed

# Install the Debian packages in $(1) that are missing, with apt-get options $(2) (as root; otherwise print the
# apt-get line and fail).
define install_debs
	@missing=$$(for p in $(1); do dpkg-query -W -f='$${Status}\n' $$p 2>/dev/null | grep -q '^install ok installed' || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "installing Debian packages:" $$missing; \
	    apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q $(2) $$missing; \
	  else \
	    echo "missing Debian packages; run: sudo apt-get install -y $$missing"; exit 1; \
	  fi; \
	fi
endef

debs:
	$(call install_debs,$(DEBS))

# Optional: ParaView's pvbatch (renders of the shell, the ParaView tests) and Xvfb for its offscreen window.
setup-viz: setup
	$(call install_debs,$(VIZ_DEBS),--no-install-recommends)

$(VENV)/.installed: pyproject.toml
	test -x $(PY) || $(SYSTEM_PYTHON) -m venv --system-site-packages $(VENV)
	$(PY) -m pip install -q --no-build-isolation -e '.[test]'
	touch $@

run: setup
	mpirun -n $(RANKS) $(VENV)/bin/workbench run $(SCENE)

# ruff (pinned in pyproject.toml's test extras, configured in its [tool.ruff]) over the whole tree.
lint: setup
	$(VENV)/bin/ruff check .

# The fast tier (tests marked fast): every study at coarse resolution, the serial-vs-2-ranks equality and
# the bad-input paths, in under 5 minutes. test-full runs every other test (hard cases and accuracy ladders
# included); CI runs both. MARK narrows either, e.g. make test MARK="not mpi".
MARK ?=
test: setup
	$(PY) -m pytest -m "fast$(if $(MARK), and ($(MARK)))" $(PYTEST_ARGS)

test-full: setup
	$(PY) -m pytest -m "not fast$(if $(MARK), and ($(MARK)))" $(PYTEST_ARGS)

# The hard cases (runs/hard/) and the accuracy ladders alone (part of test-full).
test-hard: setup
	$(PY) -m pytest -m "hard or ladder" $(PYTEST_ARGS)

bench: setup
	$(PY) benchmarks/inflation.py
	$(PY) benchmarks/collapse.py

bench-baseline: setup
	$(PY) benchmarks/baseline.py

# Run the three accuracy ladders (about 15 minutes on an idle 2-core machine) and rewrite the
# "What accuracy costs" region of docs/accuracy/README.md; the plots and ladders go beside it.
accuracy-docs: setup
	$(VENV)/bin/workbench study accuracy runs/inflation.toml runs/collapse.toml runs/modes.toml --readme docs/accuracy/README.md

# Regenerate the Scene reference, docs/scene_reference.md, and the JSON Schemas of scene and sweep files,
# docs/scene.schema.json and docs/sweep.schema.json (after make accuracy-docs: the presets are in the schema).
docs: setup
	$(PY) -c "import pathlib, workbench.core.scene_docs as s; pathlib.Path('docs/scene_reference.md').write_text(s.reference_markdown())"
	$(PY) -c "import workbench.core.scene_json_schema as j; j.write_json_schemas('docs')"

# Run the tests that record what they verify (about five minutes) and regenerate docs/verification.json and
# docs/verification.md from their entries and the committed accuracy ladders (docs/accuracy/*.json).
verification: setup
	$(PY) -m workbench.core.verification_report --run

# The README's picture, docs/images/headline.png, from a fresh headline run (needs make setup-viz).
pictures: setup-viz
	$(VENV)/bin/workbench run runs/collapse.toml --out results/pictures --quiet
	$(PY) -m workbench.post.front_picture results/pictures docs/images/headline.png

clean:
	rm -rf $(VENV) results *.egg-info
