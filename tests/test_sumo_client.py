"""The SUMO client module: libsumo when installed, else TraCI (eclipse-sumo 1.8.0 ships no
libsumo); SVMIX_SUMO_CLIENT picks one."""

from __future__ import annotations

import pytest

pytest.importorskip("sumo", reason="SUMO is not installed: pip install 'svmix[sumo]'")

from svmix.sumo import client as C  # noqa: E402


@pytest.fixture(autouse=True)
def _fresh(monkeypatch):
    monkeypatch.setattr(C, "_CLIENT", None)


def test_bad_client_name_is_a_clear_error(monkeypatch):
    monkeypatch.setenv("SVMIX_SUMO_CLIENT", "socket")
    with pytest.raises(ValueError, match="SVMIX_SUMO_CLIENT='socket' is invalid"):
        C.client()


def test_traci_on_request(monkeypatch):
    pytest.importorskip("traci", reason="TraCI is not installed: pip install 'svmix[sumo]'")
    monkeypatch.setenv("SVMIX_SUMO_CLIENT", "traci")
    assert C.client().__name__ == "traci"


def test_libsumo_by_default(monkeypatch):
    pytest.importorskip("libsumo",
                        reason="libsumo is not installed: pip install 'svmix[sumo]'")
    monkeypatch.delenv("SVMIX_SUMO_CLIENT", raising=False)
    assert C.client().__name__ == "libsumo"
