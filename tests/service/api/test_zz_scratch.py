import time
from fastapi.testclient import TestClient
from service.app import create_app
from service.settings import Settings

def test_x(backend, tmp_path, monkeypatch):
    monkeypatch.delenv("SIMKNOT_API_TOKEN", raising=False)
    monkeypatch.delenv("SIMKNOT_WORKER_TOKEN", raising=False)
    s = Settings(data_dir=tmp_path/"d", database_url=backend["database_url"], broker_url="redis://127.0.0.1:1/0", run_reaper=False)
    with TestClient(create_app(s)) as c:
        h={"Authorization": "Bearer "+(s.data_dir/"api-token").read_text().strip()}
        t=time.time()
        r=c.post("/api/v1/tasks", json={"name":"a","env_id":"InvertedPendulum-v5"}, headers=h)
        print(r.status_code, r.json(), time.time()-t)
        t=time.time()
        r=c.get("/readyz")
        print(r.status_code, r.headers, r.json(), time.time()-t)
