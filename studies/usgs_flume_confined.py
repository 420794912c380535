"""usgs_flume_confined: see studies.experiments; python -m studies.usgs_flume_confined [--out FOLDER] [--analyze-only]."""

from .report import main

if __name__ == "__main__":
    main("usgs_flume_confined")
