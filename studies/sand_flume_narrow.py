"""sand_flume_narrow: see studies.experiments; python -m studies.sand_flume_narrow [--out FOLDER] [--analyze-only]."""

from .report import main

if __name__ == "__main__":
    main("sand_flume_narrow")
