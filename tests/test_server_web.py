"""The web dashboard (DESIGN 5): static files served at ``/`` and ``/web/``, self-contained."""

from __future__ import annotations

import re

from fastapi.testclient import TestClient

from server.app import WEB_DIR, create_app

DASHBOARD_FILES = ("index.html", "dashboard.js", "dashboard.css")
KEY_IDS = ("map", "status", "explore", "stop", "reset", "scenario", "metrics", "coverage")


def test_index_served_with_key_elements() -> None:
    with TestClient(create_app(speed=20)) as client:
        response = client.get("/")
        assert response.status_code == 200
        assert response.headers["content-type"].startswith("text/html")
        html = response.text
        for element_id in KEY_IDS:
            assert f'id="{element_id}"' in html, element_id
        assert "/web/dashboard.js" in html
        assert "/web/dashboard.css" in html


def test_assets_served_with_content_types() -> None:
    with TestClient(create_app(speed=20)) as client:
        js = client.get("/web/dashboard.js")
        assert js.status_code == 200
        assert js.headers["content-type"].split(";")[0] in ("text/javascript", "application/javascript")
        assert "/api/stream" in js.text
        css = client.get("/web/dashboard.css")
        assert css.status_code == 200
        assert css.headers["content-type"].startswith("text/css")
        assert client.get("/web/missing.js").status_code == 404


def test_api_still_served_beside_the_dashboard() -> None:
    with TestClient(create_app(speed=20)) as client:
        assert client.get("/api/state").status_code == 200
        assert client.get("/api/scenarios").json()


def test_dashboard_fetches_nothing_external() -> None:
    for name in DASHBOARD_FILES:
        text = (WEB_DIR / name).read_text(encoding="utf-8")
        assert "http://" not in text, name
        assert "https://" not in text, name
        assert "//cdn" not in text.lower(), name


def test_dashboard_uses_only_the_api() -> None:
    """Every absolute path the script fetches lies under /api (or is the page's own /web files)."""
    js = (WEB_DIR / "dashboard.js").read_text(encoding="utf-8")
    paths = set(re.findall(r'"(/[a-z][^"]*)', js))
    assert paths, "no request paths found"
    assert all(p.startswith("/api/") for p in paths), paths
