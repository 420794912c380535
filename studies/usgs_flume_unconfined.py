"""usgs_flume_unconfined: see studies.experiments; python -m studies.usgs_flume_unconfined [--out FOLDER] [--analyze-only]."""

from .report import main

if __name__ == "__main__":
    main("usgs_flume_unconfined")
