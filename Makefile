# bindelta's two set-up commands: `make demo` (the main job) and `make test`.
# Each creates .venv when missing, installs the project into it, and makes sure the
# OSMesa library for offscreen rendering is present (installed from Debian's
# packages when missing and run as root; otherwise the exact command is printed).

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.bindelta-installed

.PHONY: demo test osmesa venv clean-venv

demo: venv osmesa
	@echo "== bindelta demo: offscreen render of the orientation test scene"
	$(BIN)/bindelta info --sheet runs/demo/test_scene.png
	@echo
	@echo "(runs/demo/test_scene.png: the orientation box, front red, right green, top white,"
	@echo "at 8 viewpoints in the Pascal3D+ camera convention)"
	@echo "== the bundled procedural CAD library: every model at azimuth 30, elevation 15"
	$(BIN)/bindelta assets sheet --out runs/demo/library_sheet.png --size 96
	@echo "== Render-for-CNN-style training images of every category (resumable: a second run reuses them)"
	$(BIN)/bindelta render --category all --n 32 --size 128 --shard-size 32 --out runs/demo/data \
	  --preview runs/demo/render_preview.png
	@echo
	@echo "Wrote runs/demo/test_scene.png, runs/demo/library_sheet.png, runs/demo/render_preview.png"
	@echo "and runs/demo/data/{category}/shard-*.tar with manifest.json."
	@echo "Not in this demo yet: training and evaluation (bindelta train, bindelta eval; see the README)."
	@echo "The end-to-end demo (render -> train M_G+ and R_G -> eval) replaces this one with its own issue."

test: venv osmesa
	$(BIN)/python -m pytest

venv: $(STAMP)

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || { echo "== creating $(VENV)"; $(PYTHON) -m venv $(VENV); }
	@echo "== installing bindelta and its dependencies into $(VENV) (first time: about 2 minutes)"
	$(BIN)/python -m pip install --disable-pip-version-check -q -e '.[dev]'
	@touch $@

osmesa:
	@if { ldconfig -p 2>/dev/null || /sbin/ldconfig -p 2>/dev/null; } | grep -q 'libOSMesa\.so'; then :; \
	elif [ "$$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then \
	  echo "== installing libosmesa6 (Debian) for offscreen rendering"; \
	  { DEBIAN_FRONTEND=noninteractive apt-get install -y -q libosmesa6 >/dev/null 2>&1 || \
	    { apt-get update -q >/dev/null 2>&1 && DEBIAN_FRONTEND=noninteractive apt-get install -y -q libosmesa6 >/dev/null; }; } || \
	  { echo "error: apt-get could not install libosmesa6; install it by hand: apt-get install -y libosmesa6"; exit 1; }; \
	else \
	  echo "error: offscreen rendering needs the OSMesa library, which is missing; run: sudo apt-get install -y libosmesa6"; exit 1; \
	fi

clean-venv:
	rm -rf $(VENV)
