"""The dask dashboard that ``runout run`` links to opens (bokeh installed), and the progress bar shows members per
minute and the time left."""

import io
import urllib.request
from urllib.parse import urlparse

from tqdm import tqdm

from ensemble.runner import BAR_FORMAT, _per_minute, local_cluster, progress_bar


def test_the_dashboard_of_the_local_cluster_opens():
    from distributed import Client
    cluster = local_cluster(1, processes=False)
    try:
        with Client(cluster) as client:
            link = urlparse(client.dashboard_link)
            assert link.path == "/status"
            with urllib.request.urlopen(f"http://127.0.0.1:{link.port}/status", timeout=20) as r:
                status, body = r.status, r.read().decode()
    finally:
        cluster.close()
    assert status == 200
    assert "needs bokeh" not in body and "Dask Diagnostic UI" in body


def test_the_bar_shows_members_per_minute_and_the_time_left():
    line = tqdm.format_meter(10, 40, 60.0, bar_format=BAR_FORMAT, per_minute=_per_minute(10, 60.0, None),
                             postfix="done=10")
    assert "10/40 members" in line and "10 members/min" in line and "03:00 left" in line, line
    assert _per_minute(10, 60.0, 0.5) == "30" and _per_minute(0, 0.0, None) == "?"
    out = io.StringIO()
    bar = progress_bar(4, file=out, disable=False, mininterval=0)
    bar.update(1)
    bar.close()
    assert "1/4 members" in out.getvalue() and "members/min" in out.getvalue() and " left" in out.getvalue()
