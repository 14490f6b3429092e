# bindelta's two set-up commands: `make demo` (the main job) and `make test`.
# Each creates .venv when missing, installs the project into it, and makes sure the
# OSMesa library for offscreen rendering is present (installed from Debian's
# packages when missing and run as root; otherwise the exact command is printed).

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.bindelta-installed

.PHONY: demo test osmesa venv clean-venv

DEMO := runs/demo

demo: venv osmesa
	@echo "== 1/6 offscreen rendering check (the orientation test scene: $(DEMO)/test_scene.png)"
	$(BIN)/bindelta info --sheet $(DEMO)/test_scene.png
	@echo "== 2/6 render 600 images per category from the bundled CAD library (resumable: a second run reuses them)"
	$(BIN)/bindelta render --category all --n 600 --size 64 --shard-size 300 --out $(DEMO)/data \
	  --preview $(DEMO)/render_preview.png
	@echo "== 3/6 train M_G+ (1 epoch of M_S+ first) on the train models' renders, quick preset"
	$(BIN)/bindelta train M_G+ --rendered $(DEMO)/data --out $(DEMO)/M_G+ --preset quick --resume
	@echo "== 4/6 train the R_G baseline, quick preset"
	$(BIN)/bindelta train R_G --rendered $(DEMO)/data --out $(DEMO)/R_G --preset quick --resume
	@echo "== 5/6 evaluate both on the held-out models' renders"
	$(BIN)/bindelta eval --split rendered --root $(DEMO)/data --checkpoint $(DEMO)/M_G+
	$(BIN)/bindelta eval --split rendered --root $(DEMO)/data --checkpoint $(DEMO)/R_G
	@echo "== 6/6 report"
	$(BIN)/bindelta report $(DEMO)/M_G+ $(DEMO)/R_G --split rendered --out $(DEMO)/report.md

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
