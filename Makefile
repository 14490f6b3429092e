# bindelta's two set-up commands: `make demo` (the main job) and `make test`.
# Each creates .venv when missing, installs the project into it, and makes sure the
# OSMesa library for offscreen rendering is present (installed from Debian's
# packages when missing and run as root; otherwise the exact command is printed).

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.bindelta-installed

.PHONY: demo test transfer osmesa venv clean-venv

DEMO := runs/demo
# The demo's sizes, chosen by measurement on this project's 2-core CPU (no GPU), Dec 2026:
# - backbone: the bundled ImageNet EfficientNet-Lite0 (bindelta train --list-backbones) at 64 px,
#   channels_last: 113 img/s for an M_G+ training step of 4 categories x 16 (ResNet-18 from random
#   weights: 145 img/s, but M_G+ did not learn pose from it in this budget);
# - categories: aeroplane, car, chair, sofa. All 12 took 10.6 min for M_G+ alone and reached
#   35.0 degrees (bottle and diningtable, symmetric, near 100): the heads run on every sample for
#   the authors' whole-batch BatchNorm, so 12 categories cost 1.3x the step of 4, and each
#   category needs its own images;
# - 1500 renders per category over the library's 100 models (1050 of the 70 train models), 64 px:
#   about 35 s; measured on a fresh clone with the authors' loss reductions (2026-12-16):
#   M_G+ 15.1 degrees, Acc 0.707, R_G 81.3, against 77.0 for the best image-independent guess,
#   8 min 13 s on an idle machine (benchmarks/results/demo/);
# - M_G+: 16 per category per batch, 150 warm-up steps of M_S+, 3 epochs of 100 steps, Adam 1e-3
#   x 0.3 per epoch (3e-4 reached 21.7 degrees where 1e-3 reached 10.3 at 650 steps);
# - R_G: the same batches, 3 epochs of 80 steps;
# - workers 0 with decoded images cached in memory: on 2 cores a DataLoader worker competes with
#   the training step for a core, and 1050 x 4 decoded 64 px images take 52 MB.
# (the demo's pictures are passed --overwrite: runs/demo is the Makefile's own folder, and a
# picture made by an older bindelta is not listed as bindelta's)
DEMO_CATEGORIES := aeroplane,car,chair,sofa
# (--preset quick is these settings; they are spelled out here to be seen)
DEMO_TRAIN := --preset quick --rendered-per-category 16 --lr 1e-3 --lr-decay 0.3 --workers 0 --cache-images --resume

demo: venv osmesa
	@echo "== 1/6 offscreen rendering check (the orientation test scene: $(DEMO)/test_scene.png)"
	$(BIN)/bindelta info --sheet $(DEMO)/test_scene.png --overwrite
	@echo "== 2/6 render 1500 images of each of $(DEMO_CATEGORIES) from the bundled CAD library (resumable)"
	$(BIN)/bindelta render --category $(DEMO_CATEGORIES) --n 1500 --size 64 --shard-size 500 --workers 2 \
	  --out $(DEMO)/data --preview $(DEMO)/render_preview.png --overwrite
	@echo "== 3/6 train M_G+ (150 steps of M_S+ first) on the train models' renders, ImageNet EfficientNet-Lite0"
	$(BIN)/bindelta train M_G+ --rendered $(DEMO)/data --out $(DEMO)/M_G+ $(DEMO_TRAIN) \
	  --init-steps 150 --steps-per-epoch 100 --epochs 3
	@echo "== 4/6 train the R_G baseline on the same data"
	$(BIN)/bindelta train R_G --rendered $(DEMO)/data --out $(DEMO)/R_G $(DEMO_TRAIN) --steps-per-epoch 80 --epochs 3
	@echo "== 5/6 evaluate both on the held-out models' renders"
	$(BIN)/bindelta eval --split rendered --root $(DEMO)/data --checkpoint $(DEMO)/M_G+
	$(BIN)/bindelta eval --split rendered --root $(DEMO)/data --checkpoint $(DEMO)/R_G
	@echo "== 6/6 report: both tables beside the best image-independent guess and a random rotation"
	$(BIN)/bindelta report $(DEMO)/M_G+ $(DEMO)/R_G --split rendered --out $(DEMO)/report.md

# `make transfer`: train on the bundled library, test on a real ShapeNet chair (issue 16).
# The recipe of benchmarks/real_cad.py: the library's 100 models per category (70 train), part
# colours and procedural textures redrawn per render (--materials textured), photo-like
# augmentation in training (--augment: box jitter, colour, blur, noise, JPEG), the ImageNet
# EfficientNet-Lite0 at 96 px (at 64 px the real chair's thin frame is 1-2 pixels wide), twice
# the demo's steps, and for M_G+ the learning rate ramped up over the first 100 steps after
# its warm-up (--lr-ramp: without it the seed decided whether the run held; README
# "Synthetic to real"). Test sets: ground-truth box crops (as Pascal3D+ cuts its test objects) of the library's
# held-out models and, when $(REFERENCE) is there, of the real ShapeNetCore chair, both over the
# SUN photos of $(REFERENCE)/backgrounds (no training image shows a photo; without them the
# held-out set uses procedural backgrounds and the real chair is skipped, said in one line).
TRANSFER := runs/transfer
TRANSFER_CATEGORIES := aeroplane,car,chair
REFERENCE ?= ../shared/reference
TRANSFER_N := 3000
TRANSFER_SIZE := 96
TRANSFER_TEST_N := 600
TRANSFER_STEPS := 200
TRANSFER_INIT := 300
TRANSFER_RAMP := 100
TRANSFER_SEED := 0
TRANSFER_TRAIN = --preset quick --size $(TRANSFER_SIZE) --rendered-per-category 16 --lr 1e-3 --lr-decay 0.3 --workers 0 --cache-images \
  --augment --steps-per-epoch $(TRANSFER_STEPS) --epochs 3 --seed $(TRANSFER_SEED) --resume
TRANSFER_BG = $(if $(wildcard $(REFERENCE)/backgrounds),--backgrounds $(REFERENCE)/backgrounds,)

transfer: venv osmesa
	@echo "== 1/5 render $(TRANSFER_N) training images of each of $(TRANSFER_CATEGORIES) (random colours and textures, resumable)"
	$(BIN)/bindelta render --category $(TRANSFER_CATEGORIES) --n $(TRANSFER_N) --size $(TRANSFER_SIZE) --shard-size 500 \
	  --workers 2 --materials textured --out $(TRANSFER)/data --preview $(TRANSFER)/render_preview.png --overwrite
	@echo "== 2/5 test sets: ground-truth box crops of the held-out library models (and the real chair)"
	$(BIN)/bindelta render --category $(TRANSFER_CATEGORIES) --n $(TRANSFER_TEST_N) --size $(TRANSFER_SIZE) --shard-size 600 --workers 2 --seed 1 \
	  --crop box $(TRANSFER_BG) --out $(TRANSFER)/test-library
	@if [ -f $(REFERENCE)/shapenet_chair/model.obj ]; then \
	  $(BIN)/bindelta render --category chair --n $(TRANSFER_TEST_N) --size $(TRANSFER_SIZE) --shard-size 600 --workers 2 --seed 1 --crop box \
	    $(TRANSFER_BG) --models $(REFERENCE)/shapenet_chair/model.obj --frame shapenet --out $(TRANSFER)/test-real-chair; \
	else echo "note: $(REFERENCE)/shapenet_chair/model.obj is not here: the real-chair test is skipped"; fi
	@echo "== 3/5 train M_G+ ($(TRANSFER_INIT) steps of M_S+ first, then the learning rate ramped over $(TRANSFER_RAMP) steps) and C on the train models' renders"
	$(BIN)/bindelta train M_G+ --rendered $(TRANSFER)/data --out $(TRANSFER)/M_G+ $(TRANSFER_TRAIN) --init-steps $(TRANSFER_INIT) \
	  --lr-ramp $(TRANSFER_RAMP)
	$(BIN)/bindelta train C --rendered $(TRANSFER)/data --out $(TRANSFER)/C $(TRANSFER_TRAIN)
	@echo "== 4/5 evaluate both on the held-out library models (and the real chair)"
	for m in M_G+ C; do \
	  $(BIN)/bindelta eval --split rendered --root $(TRANSFER)/test-library --checkpoint $(TRANSFER)/$$m \
	    --out $(TRANSFER)/$$m/eval-held-out-library || exit 1; \
	  if [ -d $(TRANSFER)/test-real-chair ]; then \
	    $(BIN)/bindelta eval --split rendered --root $(TRANSFER)/test-real-chair --models all \
	      --checkpoint $(TRANSFER)/$$m --out $(TRANSFER)/$$m/eval-real-chair || exit 1; fi; \
	done
	@echo "== 5/5 reports beside the best image-independent guess and a random rotation"
	$(BIN)/bindelta report $(TRANSFER)/M_G+ $(TRANSFER)/C --split held-out-library --out $(TRANSFER)/report-held-out-library.md
	@if [ -d $(TRANSFER)/test-real-chair ]; then \
	  $(BIN)/bindelta report $(TRANSFER)/M_G+ $(TRANSFER)/C --split real-chair --out $(TRANSFER)/report-real-chair.md; fi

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
