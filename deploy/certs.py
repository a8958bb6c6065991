"""Development PKI for mTLS between the robot workstation and the GPU box: one CA, one certificate per service.

    python -m deploy.certs                       # certs/ : ca.pem ca.key + <name>.pem <name>.key per identity
    python -m deploy.certs --router-host 192.0.2.10 --router-host robot.lan   # the names the GPU box dials
    python -m deploy.certs --renew               # new leaf certificates from the existing CA (rotation)
    python -m deploy.certs --check               # print subject, expiry and days left; exit 1 if any < 14 days

Each service certificate's subject common name (CN) is the service name; the router's ACL
(``deploy.acl``) grants rights by that CN, so a key file *is* the service's identity: give each host only the
keys of the services it runs (the GPU box gets ``policy_server.key``, never ``wbc.key``). Names are service names
(``python -m services.drivers.rby1`` is ``rby1``), plus ``operator``: the person who resets the robot after a fault
(``python -m services.drivers.rby1.reset``; its key stays on the operator's machine). The router
certificate carries the addresses clients dial (``localhost``, ``127.0.0.1``, ``::1`` plus ``--router-host``) as
subjectAltNames, since zenoh checks the name on connect.

Keys are ECDSA P-256, certificates X.509 v3 (CA: ``basicConstraints CA:TRUE, pathlen 0``; leaves: both
``serverAuth`` and ``clientAuth``). Validity: CA ``--ca-days`` (default 1825), leaves ``--days`` (default 90).

Rotation (see README "mTLS and access control"): ``--renew`` keeps ``ca.key`` and re-issues every leaf; copy
the new ``<name>.pem``/``<name>.key`` to its host and restart that service (an open zenoh link keeps working
with the old certificate unless ``close_link_on_expiration`` is set; new connections use the new one). A new CA
(``--new-ca``) invalidates every leaf at once: distribute ``ca.pem`` and all leaves together.
"""

from __future__ import annotations

import argparse
import datetime as dt
import ipaddress
import os
import sys
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from common.keys import check_id
from deploy.acl import ROLES

ROUTER_NAME = "router"
#: the router and every identity the ACL knows get a certificate by default
DEFAULT_NAMES = (ROUTER_NAME, *ROLES)
LOCAL_HOSTS = ("localhost", "127.0.0.1", "::1")
WARN_DAYS = 14


@dataclass(frozen=True)
class CertInfo:
    name: str
    common_name: str
    not_before: dt.datetime
    not_after: dt.datetime
    issuer: str
    san: tuple[str, ...]

    def days_left(self, now: dt.datetime | None = None) -> float:
        now = now or dt.datetime.now(dt.UTC)
        return (self.not_after - now).total_seconds() / 86400.0


def _key() -> ec.EllipticCurvePrivateKey:
    return ec.generate_private_key(ec.SECP256R1())


def _write_key(path: Path, key: ec.EllipticCurvePrivateKey) -> None:
    data = key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()
    )
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.chmod(path, 0o600)


def _write_cert(path: Path, cert: x509.Certificate) -> None:
    path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))


def _san(hosts: Iterable[str]) -> x509.SubjectAlternativeName:
    names: list[x509.GeneralName] = []
    for h in dict.fromkeys(hosts):
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(h)))
        except ValueError:
            names.append(x509.DNSName(h))
    return x509.SubjectAlternativeName(names)


def make_ca(
    out: Path, days: int, now: dt.datetime | None = None
) -> tuple[x509.Certificate, ec.EllipticCurvePrivateKey]:
    now = now or dt.datetime.now(dt.UTC)
    key = _key()
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "HoMMI development CA")])
    cert = (
        x509.CertificateBuilder()
        .subject_name(name)
        .issuer_name(name)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                key_cert_sign=True,
                crl_sign=True,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .sign(key, hashes.SHA256())
    )
    out.mkdir(parents=True, exist_ok=True)
    _write_key(out / "ca.key", key)
    _write_cert(out / "ca.pem", cert)
    return cert, key


def load_ca(out: Path) -> tuple[x509.Certificate, ec.EllipticCurvePrivateKey]:
    cert_p, key_p = out / "ca.pem", out / "ca.key"
    if not cert_p.is_file() or not key_p.is_file():
        raise FileNotFoundError(f"no CA in {out} (ca.pem + ca.key); run `python -m deploy.certs --out {out}` first")
    cert = x509.load_pem_x509_certificate(cert_p.read_bytes())
    key = serialization.load_pem_private_key(key_p.read_bytes(), password=None)
    if not isinstance(key, ec.EllipticCurvePrivateKey):
        raise ValueError(f"{key_p} is not an EC private key")
    return cert, key


def make_leaf(
    out: Path,
    name: str,
    ca: tuple[x509.Certificate, ec.EllipticCurvePrivateKey],
    days: float,
    hosts: Iterable[str] = (),
    now: dt.datetime | None = None,
) -> x509.Certificate:
    """``<name>.pem``/``<name>.key`` with CN = ``name``, signed by ``ca``; ``hosts`` become subjectAltNames."""
    check_id(name, "certificate name")
    now = now or dt.datetime.now(dt.UTC)
    ca_cert, ca_key = ca
    key = _key()
    cert = (
        x509.CertificateBuilder()
        .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)]))
        .issuer_name(ca_cert.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=True,
                key_cert_sign=False,
                crl_sign=False,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(
            x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]), critical=False
        )
        .add_extension(_san([name, *hosts]), critical=False)
        .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
        .sign(ca_key, hashes.SHA256())
    )
    out.mkdir(parents=True, exist_ok=True)
    _write_key(out / f"{name}.key", key)
    _write_cert(out / f"{name}.pem", cert)
    return cert


def generate(
    out: Path,
    names: Iterable[str] = DEFAULT_NAMES,
    router_hosts: Iterable[str] = (),
    days: float = 90,
    ca_days: int = 1825,
    renew: bool = False,
    new_ca: bool = False,
) -> list[Path]:
    """Create (or, with ``renew``, re-issue from the existing CA) the CA and a certificate per name."""
    out = Path(out)
    if new_ca or not (out / "ca.pem").is_file():
        if renew and not new_ca:
            raise FileNotFoundError(f"--renew needs the existing CA in {out}")
        ca = make_ca(out, ca_days)
    else:
        ca = load_ca(out)
    written = [out / "ca.pem"]
    for n in names:
        hosts = [*LOCAL_HOSTS, *router_hosts] if n == ROUTER_NAME else []
        if not renew and not new_ca and (out / f"{n}.pem").is_file():
            continue  # keep what exists: `make certs` is idempotent
        make_leaf(out, n, ca, days, hosts)
        written.append(out / f"{n}.pem")
    return written


def inspect(path: Path) -> CertInfo:
    cert = x509.load_pem_x509_certificate(path.read_bytes())
    cn = cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    try:
        san_ext = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
        san = tuple(str(v.value) for v in san_ext)
    except x509.ExtensionNotFound:
        san = ()
    return CertInfo(
        name=path.stem,
        common_name=str(cn[0].value) if cn else "",
        not_before=cert.not_valid_before_utc,
        not_after=cert.not_valid_after_utc,
        issuer=cert.issuer.rfc4514_string(),
        san=san,
    )


def check(out: Path, warn_days: float = WARN_DAYS) -> tuple[list[CertInfo], list[str]]:
    """Every certificate in ``out`` and the problems found (expiring soon, expired, not issued by ca.pem)."""
    infos, problems = [], []
    ca_cert = x509.load_pem_x509_certificate((out / "ca.pem").read_bytes())
    for p in sorted(out.glob("*.pem")):
        info = inspect(p)
        infos.append(info)
        left = info.days_left()
        if left < 0:
            problems.append(f"{p.name}: expired {-left:.1f} days ago")
        elif left < warn_days:
            problems.append(f"{p.name}: expires in {left:.1f} days (renew: python -m deploy.certs --renew)")
        if p.name != "ca.pem":
            cert = x509.load_pem_x509_certificate(p.read_bytes())
            try:
                cert.verify_directly_issued_by(ca_cert)
            except (ValueError, TypeError, Exception) as e:  # InvalidSignature is not a ValueError
                problems.append(f"{p.name}: not issued by ca.pem ({type(e).__name__})")
    return infos, problems


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m deploy.certs", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="certs", help="folder (git-ignored) for ca.pem and <name>.pem/.key")
    ap.add_argument("--name", action="append", default=[], help=f"identities (default: {', '.join(DEFAULT_NAMES)})")
    ap.add_argument("--router-host", action="append", default=[], help="extra name/IP the router is dialled by")
    ap.add_argument("--days", type=float, default=90, help="leaf validity in days")
    ap.add_argument("--ca-days", type=int, default=1825, help="CA validity in days")
    ap.add_argument("--renew", action="store_true", help="re-issue every leaf from the existing CA")
    ap.add_argument("--new-ca", action="store_true", help="a new CA and new leaves (all hosts need the new files)")
    ap.add_argument("--check", action="store_true", help="list certificates and expiry; exit 1 on problems")
    args = ap.parse_args(argv)
    out = Path(args.out)
    if args.check:
        infos, problems = check(out)
        for i in infos:
            print(f"{i.name:16s} CN={i.common_name:16s} until {i.not_after:%Y-%m-%d %H:%M} UTC ({i.days_left():.0f} d)")
        for p in problems:
            print(f"problem: {p}", file=sys.stderr)
        sys.exit(1 if problems else 0)
    try:
        written = generate(
            out, args.name or DEFAULT_NAMES, args.router_host, args.days, args.ca_days, args.renew, args.new_ca
        )
    except (FileNotFoundError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    for p in written:
        i = inspect(p)
        print(f"{p}  CN={i.common_name}  until {i.not_after:%Y-%m-%d} UTC  SAN={','.join(i.san)}")


if __name__ == "__main__":
    main()
