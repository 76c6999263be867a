"""TLS endpoints between nodes: a certificate signed by the CA given is accepted, another CA is
refused, and with --tls-mtls a client needs a certificate of its own."""
import shutil
import subprocess

import pytest

from pipeline.loopback import free_port

pytestmark = pytest.mark.skipif(shutil.which("openssl") is None, reason="needs openssl to make certificates")

GRAPH = "graph: pair\nrate: 100\nframe: 10\nblocks:\n  src: {type: sine_wave, frequency: 2.0}\n" \
        "  g: {type: gain, gain: 2.0}\nwires:\n  - src -> g\nnodes:\n  acq: [src]\n  work: [g]\n"


def make_ca(folder, name):
    key, pem = folder / f"{name}.key", folder / f"{name}.pem"
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", key, "-out", pem,
                    "-days", "2", "-subj", f"/CN={name}"], check=True, capture_output=True)
    return key, pem


def make_cert(folder, ca_key, ca_pem, name):
    key, csr, pem, ext = (folder / f"{name}.{s}" for s in ("key", "csr", "pem", "cnf"))
    ext.write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\nbasicConstraints=CA:FALSE\n"
                   "keyUsage=digitalSignature,keyEncipherment\nextendedKeyUsage=serverAuth,clientAuth\n")
    subprocess.run(["openssl", "req", "-newkey", "rsa:2048", "-nodes", "-keyout", key, "-out", csr,
                    "-subj", "/CN=localhost"], check=True, capture_output=True)
    subprocess.run(["openssl", "x509", "-req", "-in", csr, "-CA", ca_pem, "-CAkey", ca_key, "-CAcreateserial",
                    "-out", pem, "-days", "2", "-extfile", ext], check=True, capture_output=True)
    return key, pem


@pytest.fixture
def pki(tmp_path):
    ca_key, ca = make_ca(tmp_path, "ca")
    other_key, other_ca = make_ca(tmp_path, "other-ca")
    key, cert = make_cert(tmp_path, ca_key, ca, "node")
    graph = tmp_path / "pair.yaml"
    graph.write_text(GRAPH)
    return dict(ca=ca, other_ca=other_ca, key=key, cert=cert, graph=graph)


def listener(tx, pki, session, *extra):
    endpoint = f"tls/127.0.0.1:{free_port()}"
    proc = tx.start_cli("node", pki["graph"], "--node", "acq", "--session", session, "--listen", endpoint,
                        "--tls-root-ca", pki["ca"], "--tls-certificate", pki["cert"], "--tls-key", pki["key"],
                        "--duration", 1.0, *extra)
    return endpoint, proc


def test_two_nodes_over_tls(tx, pki):
    endpoint, acq = listener(tx, pki, "tls1")
    work = tx.cli("node", pki["graph"], "--node", "work", "--session", "tls1", "--connect", endpoint,
                  "--tls-root-ca", pki["ca"], "--duration", 1.0, "--connect-timeout", 60)
    assert work.returncode == 0, work.stderr
    assert "complete, 10 windows" in work.stderr
    acq.communicate(timeout=60)
    assert acq.returncode == 0


def test_a_certificate_from_another_ca_is_refused(tx, pki):
    endpoint, acq = listener(tx, pki, "tls2")
    work = tx.cli("node", pki["graph"], "--node", "work", "--session", "tls2", "--connect", endpoint,
                  "--tls-root-ca", pki["other_ca"], "--duration", 1.0, "--connect-timeout", 3)
    assert work.returncode == 1
    assert f"cannot reach {endpoint}" in work.stderr, work.stderr


def test_mutual_tls_needs_a_client_certificate(tx, pki):
    endpoint, acq = listener(tx, pki, "tls3", "--tls-mtls")
    anonymous = tx.cli("node", pki["graph"], "--node", "work", "--session", "tls3", "--connect", endpoint,
                       "--tls-root-ca", pki["ca"], "--duration", 1.0, "--connect-timeout", 3)
    assert anonymous.returncode == 1 and f"cannot reach {endpoint}" in anonymous.stderr
    known = tx.cli("node", pki["graph"], "--node", "work", "--session", "tls3", "--connect", endpoint,
                   "--tls-root-ca", pki["ca"], "--tls-certificate", pki["cert"], "--tls-key", pki["key"],
                   "--tls-mtls", "--duration", 1.0, "--connect-timeout", 60)
    assert known.returncode == 0, known.stderr


def test_tls_options_are_checked(tx, pki, tmp_path):
    proc = tx.cli("node", pki["graph"], "--node", "acq", "--listen", "tls/127.0.0.1:7447",
                  "--tls-root-ca", pki["ca"], "--duration", 1.0)
    assert proc.returncode == 1 and "listening on a tls/ endpoint needs --tls-certificate" in proc.stderr
    proc = tx.cli("node", pki["graph"], "--node", "acq", "--connect", "tls/127.0.0.1:7447",
                  "--tls-root-ca", tmp_path / "missing.pem", "--duration", 1.0)
    assert proc.returncode == 1 and "missing.pem: no such file" in proc.stderr
