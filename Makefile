# make install : .venv with the package and its test extras
# make test    : install when needed, then the whole suite (two concurrent lanes: scripts/test_lanes.py;
#                TEST_LANES=1 for one plain pytest)
# make demo    : install when needed, then the main job
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
WEBSTAMP:= web/node_modules/.installed

.PHONY: install test demo bench clean web sysdeps train-detector

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[test]'
	touch $(STAMP)

# Debian packages the video stream and browser tests need (ffmpeg, chromium).
sysdeps:
	@bash scripts/sysdeps.sh

web: $(WEBSTAMP)

$(WEBSTAMP): web/package.json web/package-lock.json
	cd web && npm ci --no-audit --no-fund --silent
	touch $(WEBSTAMP)

test: install sysdeps
	@if [ -f web/package.json ]; then $(MAKE) --no-print-directory web; fi
	$(BIN)/python scripts/test_lanes.py

demo: install
	@if [ -f web/package.json ]; then $(MAKE) --no-print-directory web; fi
	$(BIN)/groundstation demo

# every benchmark, each in its own process (a failing one is reported, the others run, the status is 1);
# results in out/bench, in the committed bench/results only with BENCH_SAVE=1 (make bench BENCH_SAVE=1)
bench: install
	$(BIN)/python -m bench $(BENCH_ARGS)

# the oil segmenter for colour photos (scripts/train_detector.py): torch (CPU build) as the train extra, one
# thread, nice; writes groundstation/perception/models/oil_segmenter.{onnx,json} and docs/img/segmenter_training.png,
# then the pixel classifier blended with it (scikit-learn trees, skl2onnx): models/oil_pixels.onnx and the card's blend
train-detector: install
	$(BIN)/pip install -q -e '.[train]'
	OMP_NUM_THREADS=1 nice -n 10 $(BIN)/python scripts/train_detector.py
	OMP_NUM_THREADS=1 nice -n 10 $(BIN)/python scripts/train_detector.py --pixel-model

clean:
	rm -rf $(VENV) web/node_modules out
