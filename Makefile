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
#   about 35 s; measured on a fresh clone with issue 23's library kinds (2026-12-16):
#   M_G+ 17.15 degrees, Acc 0.673, R_G 78.61, against 77.0 for the best image-independent guess,
#   7 min 7 s on an idle machine; on 2026-12-17's slower 2-core AMD EPYC the same code gave
#   M_G+ 19.06 / 0.661, R_G 77.76, in 18 min 53 s (benchmarks/results/demo/: CPU kernels differ
#   between the two machines' processors, so the weights do too);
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

# `make transfer`: train on the bundled library, test on real CAD models made elsewhere (issue 23).
# The recipe of benchmarks/real_cad.py on all 12 categories: the library's 100 models per category
# (70 train; at least 4 kinds each, assets/sheets/), part colours and procedural textures redrawn per
# render (--materials textured; a quarter of the renders in one colour, --single-colour's default, as
# files without materials render), photo-like augmentation in training (--augment), the ImageNet
# EfficientNet-Lite0 at 128 px, and for M_G+ the learning rate ramped up over the first steps after
# its warm-up (--lr-ramp). 6 renders per category a batch (72 a step over 12 categories) keeps the
# run as long as the 96 px recipe at 8 a category was (62.9 minutes against 64.2 on 2026-12-21's
# machine; the 96 px recipe took 32-38 minutes on the faster machine of 2026-12-18:
# benchmarks/results/transfer_earlier/lr5e-4_300+3x250steps_128px.md, docs/synthetic-to-real.md). Test sets,
# ground-truth box crops (as Pascal3D+ cuts its test objects) over the SUN photos of
# $(REFERENCE)/backgrounds (no training image shows a photo; without them the held-out set uses
# procedural backgrounds and the real sets are skipped):
# - the library's held-out models (30 a category);
# - every model of $(REFERENCE)/real_cad (one folder a model, named CATEGORY_NAME, its axes in the
#   frame line of its source.txt), at the library's viewpoint prior and at every azimuth alike
#   (--viewpoints azimuth: elevation -5..35, theta N(0, 6));
# - the ShapeNetCore chair of $(REFERENCE)/shapenet_chair at both distributions.
# benchmarks/transfer_summary.py then writes benchmarks/results/transfer.{md,json}: per category
# and per model at both distributions, the flip share (errors above 150 degrees), the wall time.
# (TRANSFER_MODELS="M_G+ C" adds the classification baseline: 750 more steps, about 20 minutes here.)
TRANSFER := runs/transfer
TRANSFER_CATEGORIES := all
REFERENCE ?= ../shared/reference
REAL_CAD := $(REFERENCE)/real_cad
# 4000 training renders a category (48000 in all), not 2000: at the same steps each render is seen
# about 1.6 times instead of 3. Over training seeds 0 and 1 each the four real-CAD means averaged
# 29.2 against 34.0 with 2000 and 31.3 with 8000, the held-out library 12.1 against 12.7 and 11.6 (stop 48:
# benchmarks/results/transfer_earlier/n4000_250steps.md, transfer_n4000_seed1.md and transfer_earlier/, docs/synthetic-to-real.md,
# "Why 4000 renders a category"); the 24000 renders more take about a minute at 400-470 img/s, 2 at 229
TRANSFER_N := 4000
# 128 px at 6 a category, not 96 px at 8: the same steps and minutes, the held-out library 11.51
# against 13.34 (aeroplane 23.4 against 38.2), the real-CAD prior mean 40.38 against 43.74, every
# azimuth 31.06 against 30.27 (transfer_earlier/lr5e-4_300+3x250steps_128px.md against
# transfer_earlier/lr5e-4_300+3x250steps_96px_ship_hull.md; docs/synthetic-to-real.md). The
# paper's batch is 8 a category (4 real + 4 rendered, its appendix "Implementation details") at
# the authors' 224 px (train/trainer.py's paper preset); this CPU affords neither, and 64 px had
# cost the library 15 degrees (benchmarks/results/real_cad.md).
TRANSFER_SIZE := 128
# the share of training renders in one colour (render/recipe.py SINGLE_COLOUR_SHARE, its reason).
# 0.5 was no better in the real-CAD means (37.73 / 30.14 against 36.05 / 31.53, one seed each:
# benchmarks/results/transfer_earlier/lr5e-4_300+3x250steps_128px_half_one_colour.md against
# benchmarks/results/transfer_earlier/lr5e-4_300+3x250steps_128px_boat_kinds.md), though the held-out
# library's cars flip in one colour (benchmarks/results/one_colour_boat_kinds.md)
TRANSFER_SINGLE_COLOUR := 0.25
TRANSFER_TEST_N := 150
TRANSFER_REAL_N := 80
# 6, not 3 with twice the steps (TRANSFER_STEPS=500 TRANSFER_INIT=600 TRANSFER_RAMP=200 TRANSFER_LR=3.5e-4,
# Adam's square-root scaling): that run took 38 min 33 s against 42 min 49 s, but its real-CAD means
# averaged 35.2 over two seeds against 33.8 (benchmarks/results/transfer_earlier/
# lr3.5e-4_600+3x500steps_128px_batch36{,_seed1}.md, docs/synthetic-to-real.md): not adopted
TRANSFER_PER_CATEGORY := 6
# 333, not 250 (a third more main steps: 300 + 999 of 72, 4-7 minutes more here), with the library's
# warship listed twice among the boat kinds (assets/categories.py BOAT_KINDS). 333 alone (stop 52) gained
# on the held-out library (9.73 against 11.33) and on six of the eight real categories, but read the
# carrier worse (113.3 against 86.0) and averaged 27.94 against 26.83 over the pooled real-CAD means of
# training seeds 0-2 (benchmarks/results/transfer_earlier/steps333{,_seed1,_seed2}.md); with 15 carriers
# of 100 boats instead of 6 (stop 53) the same means averaged 23.11, the held-out library 9.65 (benchmarks/results/transfer.md,
# transfer_carriers_seed1.md, transfer_carriers_seed2.md; docs/synthetic-to-real.md, "More carriers with
# a third more steps")
TRANSFER_STEPS := 333
TRANSFER_INIT := 300
TRANSFER_RAMP := 100
TRANSFER_SEED := 0
# 5e-4, not the quick preset's 1e-3: at 1e-3 the main phase of the 12-category run unlearnt (its
# training geodesic loss rose from 0.82 to 1.12 rad and the cross-entropy from 1.41 to 2.07 over
# main steps 100-250, and came back to 0.72 only as the rate decayed: runs/transfer's
# metrics.jsonl, docs/synthetic-to-real.md)
TRANSFER_LR := 5e-4
# 0: every backbone weight trains, as the authors'. 3 (the stem and 3 of EfficientNet-Lite0's 7
# stages at their ImageNet weights, train/trainer.py TrainConfig.freeze_stages) made the step 1.91x
# faster (benchmarks/results/train_step_quick_128px_batch72_freeze3.md) and make transfer 43 minutes
# instead of 57-60, but the real-CAD means were 37.44 / 36.33 and 43.20 / 43.30 at two training
# seeds against 36.05 / 31.53 (transfer_earlier/lr5e-4_300+3x250steps_128px_freeze3{,_seed1}.md
# against transfer_earlier/lr5e-4_300+3x250steps_128px_boat_kinds.md; docs/synthetic-to-real.md): not adopted.
# Since torch's CPU tensors lie on huge pages (import bindelta sets THP_MEM_ALLOC_ENABLE=1), the
# unfrozen run took 42 min 49 s (transfer_earlier/lr5e-4_300+3x250steps_128px_thp.md) and, the same
# run bit for bit on a faster day, 36 min 18 s (benchmarks/results/transfer_earlier/lr5e-4_300+3x250steps_128px_rerun.md)
TRANSFER_FREEZE := 0
# the stages frozen in M_G+'s M_S+ warm-up alone (train/trainer.py TrainConfig.init_freeze_stages: the
# heads fit on fixed ImageNet features first, Kumar et al.'s LP-FT). Empty: as TRANSFER_FREEZE, the
# warm-up training every weight as the paper's 1 epoch of M_S+. 7 made the warm-up's step 2.73x faster
# (benchmarks/results/train_step_quick_128px_batch72_freeze7.md) but left the model far behind: the
# held-out validation 42.11 degrees against 17.28 after the first main epoch, when it was stopped
# (benchmarks/results/transfer_earlier/metrics/, docs/synthetic-to-real.md): not adopted
TRANSFER_INIT_FREEZE :=
TRANSFER_MODELS := M_G+
TRANSFER_RESULTS := benchmarks/results
# a main-phase epoch from which the weights of every step are averaged (train --average-from,
# train/averaging.py: stochastic weight averaging); empty: the last weights, as the paper. 1 was
# not adopted: over training seeds 0 and 1 its four real-CAD means averaged 31.8 from the image
# alone (27.4 with --tta mirror) against 29.2 (26.0), and its held-out validation was worse at
# both (benchmarks/results/transfer_earlier/average_from1{,_seed1}.md, docs/synthetic-to-real.md)
TRANSFER_AVERAGE_FROM :=
# with --augment, the probability of Random Erasing a rectangle of each training render (train --erase,
# data/augment.py); empty: none. 0.5 (Zhong et al.'s) was not adopted: at training seeds 0-2 the pooled
# real-CAD means averaged 29.90 / 28.48 against the recipe's 27.74 / 25.91, the held-out library 12.04
# against 11.33 (benchmarks/results/transfer_earlier/erase0.5{,_seed1,_seed2}.md, docs/synthetic-to-real.md)
TRANSFER_ERASE :=
# every test set is evaluated twice: as the paper predicts (RUN/eval-SET) and with --tta mirror
# (RUN/eval-SET-mirror: each image and its mirror image pooled, train/predict.py predict_mirrored;
# boats from the image alone), which the summary's tables give, the image-alone figures beside them.
# With the run of record's model the pooling took the real-CAD means from 27.66 / 28.36 to 25.54 /
# 26.01 and gained at all three training seeds (docs/synthetic-to-real.md, "Mirror test-time
# augmentation"). Empty: the paper's prediction alone.
TRANSFER_TTA := mirror
TRANSFER_TRAIN = --preset quick --size $(TRANSFER_SIZE) --rendered-per-category $(TRANSFER_PER_CATEGORY) --lr $(TRANSFER_LR) \
  --freeze-stages $(TRANSFER_FREEZE) $(if $(TRANSFER_INIT_FREEZE),--init-freeze-stages $(TRANSFER_INIT_FREEZE),) \
  --lr-decay 0.3 --workers 0 --cache-images --augment --steps-per-epoch $(TRANSFER_STEPS) --epochs 3 --seed $(TRANSFER_SEED) --resume \
  $(if $(TRANSFER_AVERAGE_FROM),--average-from $(TRANSFER_AVERAGE_FROM),) $(if $(TRANSFER_ERASE),--erase $(TRANSFER_ERASE),)
TRANSFER_BG = $(if $(wildcard $(REFERENCE)/backgrounds),--backgrounds $(REFERENCE)/backgrounds,)
TRANSFER_TEST = --size $(TRANSFER_SIZE) --shard-size 1000 --workers 2 --seed 1 --crop box $(TRANSFER_BG)
# the test sets: name, then the render options that make it
TRANSFER_REAL_SETS := real-prior real-azimuth real-chair-prior real-chair-azimuth

transfer: venv osmesa
	@mkdir -p $(TRANSFER) && test -f $(TRANSFER)/.started || date +%s > $(TRANSFER)/.started
	@echo "== 1/5 render $(TRANSFER_N) training images of each of the 12 categories (random colours and textures, resumable)"
	$(BIN)/bindelta render --category $(TRANSFER_CATEGORIES) --n $(TRANSFER_N) --size $(TRANSFER_SIZE) --shard-size 500 \
	  --workers 2 --materials textured --single-colour $(TRANSFER_SINGLE_COLOUR) --out $(TRANSFER)/data \
	  --preview $(TRANSFER)/render_preview.png --overwrite
	@echo "== 2/5 test sets: the held-out library models, every real CAD model at the prior and at every azimuth, the real chair"
	$(BIN)/bindelta render --category $(TRANSFER_CATEGORIES) --n $(TRANSFER_TEST_N) $(TRANSFER_TEST) --out $(TRANSFER)/test-library
	@if [ -d $(REAL_CAD) ] && [ -n "$(TRANSFER_BG)" ]; then \
	  for v in prior azimuth; do \
	    $(BIN)/bindelta render --models $(REAL_CAD) --category all --n $(TRANSFER_REAL_N) --viewpoints $$v $(TRANSFER_TEST) \
	      --out $(TRANSFER)/test-real-$$v || exit 1; \
	    $(BIN)/bindelta render --models $(REFERENCE)/shapenet_chair/model.obj --frame shapenet --category chair \
	      --n $(TRANSFER_REAL_N) --viewpoints $$v $(TRANSFER_TEST) --out $(TRANSFER)/test-real-chair-$$v || exit 1; \
	  done; \
	else echo "note: $(REAL_CAD) or $(REFERENCE)/backgrounds is not here: the real-CAD tests are skipped"; fi
	@echo "== 3/5 train $(TRANSFER_MODELS) on the train models' renders (M_G+: $(TRANSFER_INIT) steps of M_S+ first, the learning rate ramped over $(TRANSFER_RAMP) steps)"
	for m in $(TRANSFER_MODELS); do \
	  $(BIN)/bindelta train $$m --rendered $(TRANSFER)/data --out $(TRANSFER)/$$m $(TRANSFER_TRAIN) \
	    $$(case $$m in M_G*) echo --init-steps $(TRANSFER_INIT) --lr-ramp $(TRANSFER_RAMP);; esac) || exit 1; \
	done
	@echo "== 4/5 evaluate on every test set"
	for m in $(TRANSFER_MODELS); do for tta in none $(TRANSFER_TTA); do \
	  if [ $$tta = none ]; then sfx=; pics=; else sfx=-$$tta; pics=--no-pictures; fi; \
	  $(BIN)/bindelta eval --split rendered --root $(TRANSFER)/test-library --checkpoint $(TRANSFER)/$$m \
	    --out $(TRANSFER)/$$m/eval-held-out-library$$sfx --tta $$tta $$pics --overwrite || exit 1; \
	  for t in $(TRANSFER_REAL_SETS); do if [ -d $(TRANSFER)/test-$$t ]; then \
	    $(BIN)/bindelta eval --split rendered --root $(TRANSFER)/test-$$t --models all --checkpoint $(TRANSFER)/$$m \
	      --out $(TRANSFER)/$$m/eval-$$t$$sfx --tta $$tta $$pics --overwrite || exit 1; fi; done; \
	done; done
	@echo "== 5/5 reports beside the best image-independent guess and a random rotation, and the summary"
	for t in held-out-library $(TRANSFER_REAL_SETS); do if [ -d $(TRANSFER)/$(firstword $(TRANSFER_MODELS))/eval-$$t ]; then \
	  $(BIN)/bindelta report $(addprefix $(TRANSFER)/,$(TRANSFER_MODELS)) --split $$t --out $(TRANSFER)/report-$$t.md --overwrite \
	    || exit 1; fi; done
	$(BIN)/python benchmarks/transfer_summary.py --work $(TRANSFER) --models "$(TRANSFER_MODELS)" --results $(TRANSFER_RESULTS) \
	  $(if $(TRANSFER_TTA),--tta $(TRANSFER_TTA),)

# The suite on TEST_WORKERS processes (pytest-xdist), a test file each at a time (a module's
# fixtures are built once), the longest files first in tests/conftest.py's order
# (--no-loadscope-reorder: xdist would otherwise order files by their number of tests), one
# torch thread each so that the workers do not fight for the cores (timings:
# benchmarks/results/suite.json, docs/benchmarks.md).
TEST_WORKERS ?= 2
test: venv osmesa
	OMP_NUM_THREADS=1 $(BIN)/python -m pytest -n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder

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
