"""Configuration from file + injected environment; the SQLite store's migrations and durability."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import pytest

from groundstation.errors import InputError, NotFoundError, StateError
from groundstation.service.config import load_config
from groundstation.service.states import MissionStatus, PlanStatus, mission_move, plan_move
from groundstation.service.store import MIGRATIONS, Store


def test_precedence_defaults_file_env_overrides(tmp_path: Path) -> None:
    cfg = tmp_path / "gs.toml"
    cfg.write_text('port = 9000\nhost = "127.0.0.1"\n[safety]\nmax_altitude_m = 80\n'
                   '[[vehicles]]\nvehicle_id = "uav1"\nkind = "uav"\nurl = "udpin://0.0.0.0:14540"\n')
    env = {"HOME": str(tmp_path), "GROUNDSTATION_PORT": "9100"}
    c = load_config(cfg, env)
    assert c.port == 9100 and c.safety.max_altitude_m == 80 and c.vehicles[0].vehicle_id == "uav1"
    assert c.data_dir == tmp_path / ".local" / "share" / "groundstation"
    assert load_config(cfg, env, port=9200).port == 9200
    js = tmp_path / "gs.json"
    js.write_text(json.dumps({"port": 9001}))
    assert load_config(js, {"HOME": str(tmp_path)}).port == 9001


@pytest.mark.parametrize("text,words", [
    ("prot = 1\n", "unknown configuration keys"),
    ("port = 99999\n", "not a TCP port"),
    ("[[vehicles]]\nvehicle_id = 'x'\nkind = 'boat'\nurl = ''\n", "kind must be"),
    ("port = [\n", "not valid"),
    ("[tokens]\nalice = 'short'\n", "shorter than 16 characters"),
    ("[tokens]\n'bad name' = 'a-long-enough-token-0123'\n", "token name 'bad name' is not allowed"),
    ("[tokens]\nalice = 'a-long-enough-token-0123'\nbob = 'a-long-enough-token-0123'\n", "must each be unique"),
    ("allowed_hosts = 'gcs.local'\n", "allowed_hosts must be a list"),
])
def test_bad_configuration_says_what_is_wrong(tmp_path: Path, text: str, words: str) -> None:
    cfg = tmp_path / "gs.toml"
    cfg.write_text(text)
    with pytest.raises(InputError, match=words):
        load_config(cfg, {"HOME": str(tmp_path)})


def test_named_tokens_and_allowed_hosts_from_the_file(tmp_path: Path) -> None:
    cfg = tmp_path / "gs.toml"
    cfg.write_text("allowed_hosts = ['gcs.local']\n[tokens]\nalice = 'alice-token-0123456789'\n"
                   "bob = 'bob-token-0123456789ab'\n")
    config = load_config(cfg, {"HOME": str(tmp_path)})
    assert config.tokens == (("alice", "alice-token-0123456789"), ("bob", "bob-token-0123456789ab"))
    assert config.allowed_hosts == ("gcs.local",)
    from groundstation.service.security import allowed_hosts

    assert allowed_hosts(config.host, config.allowed_hosts) == {"127.0.0.1", "localhost", "::1", "gcs.local"}


def test_bad_environment_value(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="GROUNDSTATION_PORT"):
        load_config(None, {"HOME": str(tmp_path), "GROUNDSTATION_PORT": "eighty"})


def test_migrations_from_an_old_database_and_refusal_of_a_newer_one(tmp_path: Path) -> None:
    path = tmp_path / "gs.sqlite3"
    conn = sqlite3.connect(path)
    conn.executescript(MIGRATIONS[0] + "; PRAGMA user_version = 1;")
    conn.execute("INSERT INTO spills(name, source, created, frame_lat, frame_lon, area_m2, geojson) "
                 "VALUES ('old', 'test', 0, 41, -8, 1, '{}')")
    conn.commit()
    conn.close()
    store = Store(path)
    assert store.db.schema_version == len(MIGRATIONS)
    assert store.spills.get(1)["name"] == "old"
    assert store.plans.list() == []
    store.close()
    conn = sqlite3.connect(path)
    conn.execute(f"PRAGMA user_version = {len(MIGRATIONS) + 5}")
    conn.commit()
    conn.close()
    with pytest.raises(InputError, match="newer than this program"):
        Store(path)


def test_store_round_trip_and_wal(tmp_path: Path) -> None:
    store = Store(tmp_path / "gs.sqlite3")
    assert store.db.query("PRAGMA journal_mode")[0]["journal_mode"] == "wal"
    sid = store.spills.add("s", "test", 41.0, -8.0, 10.0, {"type": "FeatureCollection", "features": []})
    pid = store.plans.add(sid, "draft", {"a": 1}, {"type": "FeatureCollection", "features": []}, {"r": 2},
                          [("uav1", "uav", 3, {"items": []}), ("uav1", "uav", 4, {"items": []})])
    rows = store.missions.list(plan_id=pid)
    assert [r["count"] for r in rows] == [3, 4]
    assert store.missions.for_plan_vehicle(pid, "uav1")["id"] == rows[0]["id"]
    store.missions.update(rows[0]["id"], status="completed")
    assert store.missions.for_plan_vehicle(pid, "uav1")["id"] == rows[1]["id"]    # the next sortie
    with pytest.raises(NotFoundError):
        store.plans.get(999)
    with pytest.raises(InputError):
        store.missions.update(rows[0]["id"], plan_id=3)
    e = store.events.add("x", "hello", data={"k": 1})
    assert store.events.since(e["id"] - 1)[0]["data"] == {"k": 1}
    store.close()


def test_state_transitions_are_checked() -> None:
    assert plan_move("draft", PlanStatus.APPROVED) is PlanStatus.APPROVED
    with pytest.raises(StateError, match="draft cannot become uploaded"):
        plan_move("draft", PlanStatus.UPLOADED)
    with pytest.raises(StateError):
        mission_move("planned", MissionStatus.RUNNING)


def test_replay_reads_back_what_was_recorded(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from groundstation.cli import main

    store = Store(tmp_path / "groundstation.sqlite3")
    store.events.add("command", "operator sent start to uav1", vehicle_id="uav1", who="operator@127.0.0.1")
    store.close()
    assert main(["replay", "--data-dir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "operator sent start to uav1" in out and "[operator@127.0.0.1]" in out
    assert main(["replay", "--data-dir", str(tmp_path), "--json", str(tmp_path / "r.json")]) == 0
    assert json.loads((tmp_path / "r.json").read_text())["events"][0]["kind"] == "command"
    assert main(["replay", "--data-dir", str(tmp_path / "nowhere")]) == 2
