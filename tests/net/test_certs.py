"""The development PKI: a CA and one certificate per identity, CN = service name, router names as SANs, expiry,
idempotent regeneration and rotation from the same CA."""

from __future__ import annotations

import datetime as dt
import stat
from pathlib import Path

from cryptography import x509

from deploy.certs import check, generate, inspect, load_ca, main, make_leaf


def test_generate_issues_one_certificate_per_identity(tmp_path: Path) -> None:
    out = tmp_path / "certs"
    generate(out, ("router", "wbc", "policy_server"), router_hosts=("192.0.2.10", "robot.lan"), days=30)
    for name in ("router", "wbc", "policy_server"):
        info = inspect(out / f"{name}.pem")
        assert info.common_name == name
        assert 29.9 < info.days_left() <= 30.01
        assert stat.S_IMODE((out / f"{name}.key").stat().st_mode) == 0o600
        x509.load_pem_x509_certificate((out / f"{name}.pem").read_bytes()).verify_directly_issued_by(load_ca(out)[0])
    assert {"localhost", "127.0.0.1", "192.0.2.10", "robot.lan"} <= set(inspect(out / "router.pem").san)
    infos, problems = check(out)
    assert problems == [] and len(infos) == 4


def test_regeneration_keeps_existing_and_renew_rotates_leaves_from_the_same_ca(tmp_path: Path) -> None:
    out = tmp_path / "certs"
    generate(out, ("wbc",))
    ca_before = (out / "ca.pem").read_bytes()
    wbc_before = (out / "wbc.pem").read_bytes()
    generate(out, ("wbc",))
    assert (out / "wbc.pem").read_bytes() == wbc_before  # idempotent
    generate(out, ("wbc",), renew=True)
    assert (out / "ca.pem").read_bytes() == ca_before and (out / "wbc.pem").read_bytes() != wbc_before
    assert check(out)[1] == []


def test_check_reports_expiring_and_foreign_certificates(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "certs"
    generate(out, ("wbc",))
    make_leaf(out, "sim", load_ca(out), days=3)
    generate(tmp_path / "other", ("driver",))
    (out / "driver.pem").write_bytes((tmp_path / "other" / "driver.pem").read_bytes())
    _, problems = check(out)
    assert any("sim.pem: expires in" in p for p in problems)
    assert any("driver.pem: not issued by ca.pem" in p for p in problems)
    try:
        main(["--out", str(out), "--check"])
    except SystemExit as e:
        assert e.code == 1
    assert "sim" in capsys.readouterr().out


def test_expired_certificate_is_reported(tmp_path: Path) -> None:
    out = tmp_path / "certs"
    generate(out, ())
    make_leaf(out, "wbc", load_ca(out), days=1, now=dt.datetime.now(dt.UTC) - dt.timedelta(days=3))
    assert any("wbc.pem: expired" in p for p in check(out)[1])
