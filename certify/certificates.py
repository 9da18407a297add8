"""Verifying certificates of every kind: the one entry point (``intervalcdpr verify`` uses it).

Importing the kind modules registers their verifiers with :mod:`intervalcdpr.certificate`, which
dispatches on ``data["kind"]``: ``roots`` (the engine's), ``dgp`` (:mod:`certify.dgp_checker`), ``wfw-paving``
(:mod:`certify.wfw_certificate`) and ``sensitivity-paving`` (:mod:`certify.sensitivity_certificate`).
Like those modules, this one imports nothing of the float solver tier: a certificate is re-proven in
arb from its file alone. Format: docs/certificates.md.
"""
from __future__ import annotations

import certify.dgp_checker  # noqa: F401  (registers dgp)
import certify.sensitivity_certificate  # noqa: F401  (registers sensitivity-paving)
import certify.wfw_certificate  # noqa: F401  (registers wfw-paving)
from intervalcdpr import certificate
from intervalcdpr.certificate import Verification


def verify(data: dict) -> Verification:
    """Re-prove every claim of the certificate ``data`` (any known kind) in arb; ``ok`` only if all
    hold. Raises :class:`intervalcdpr.certificate.CertificateError` for a malformed certificate."""
    return certificate.verify(data)


def verify_file(path: str) -> Verification:
    """:func:`verify` of the certificate file ``path`` (CertificateError if unreadable or not JSON)."""
    return certificate.verify_file(path)
