"""sand_flume_wide: see studies.experiments; python -m studies.sand_flume_wide [--out FOLDER] [--analyze-only]."""

from .report import main

if __name__ == "__main__":
    main("sand_flume_wide")
