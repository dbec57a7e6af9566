"""/docs loads Swagger UI from this server: it works without internet, with a token too."""

from __future__ import annotations

from fastapi.testclient import TestClient

from app.config import Settings
from app.main import SWAGGER_UI, create_app
from tests.app.conftest import BASE


def _assets(html: str) -> list[str]:
    import re

    return re.findall(r'(?:src|href)="([^"]+)"', html)


def test_docs_load_swagger_ui_from_this_server(client):
    r = client.get("/docs")
    assert r.status_code == 200
    assets = _assets(r.text)
    assert assets == [f"{SWAGGER_UI}/swagger-ui.css", f"{SWAGGER_UI}/favicon-32x32.png",
                      f"{SWAGGER_UI}/swagger-ui-bundle.js"]
    assert "http" not in r.text.split("<body>")[1].split("</script>")[0]
    assert '"validatorUrl": null' in r.text  # no badge fetched from the online validator
    for a in assets:
        got = client.get(a)
        assert got.status_code == 200 and len(got.content) > 500, a
    assert b"SwaggerUIBundle" in client.get(assets[-1]).content
    assert client.get(f"{SWAGGER_UI}/LICENSE").text.lstrip().startswith("Apache License")


def test_docs_behind_a_token_load_the_same_assets(tmp_path):
    settings = Settings(sessions=tmp_path / "s", token="s3cret")
    with TestClient(create_app(settings), base_url=BASE) as c:
        assert c.get("/docs").status_code == 401
        r = c.get("/docs?token=s3cret")
        assert r.status_code == 200 and "url: '/openapi.json?token=s3cret'" in r.text
        assert _assets(r.text)[-1] == f"{SWAGGER_UI}/swagger-ui-bundle.js"
        assert c.get(f"{SWAGGER_UI}/swagger-ui.css").status_code == 200
        headers = {"Authorization": "Bearer s3cret"}
        assert c.get("/docs", headers=headers).status_code == 200
