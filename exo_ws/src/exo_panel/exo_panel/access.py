"""Who may use the panel (rclpy-free): the bearer token, its file, the origin rule, loopback.

The token is made at the first start (``secrets.token_urlsafe``, 32 bytes) and kept in a file that
only its owner may read (mode 0600, in a directory of mode 0700); a later start reads it again, so
a tablet that stored it keeps working. A token file that others may read or write is refused (its
path and the ``chmod`` that fixes it in the message): the token moves a person's legs.

Requests carry it as ``Authorization: Bearer <token>``; the WebSocket (a browser cannot set its
headers) as its first message. Compared in constant time.

Origin: a browser names the page a request comes from in ``Origin``. A POST or WebSocket whose
Origin is not the panel's own (the request's ``Host``) is refused, so another page open in the
same browser cannot press a button. A request without Origin (curl, a script) is not a browser's
cross-site request and passes this check; it still needs the token.
"""
from __future__ import annotations

import hmac
import ipaddress
import os
import secrets
import stat
from pathlib import Path
from urllib.parse import urlsplit


class AccessError(RuntimeError):
    """The token file cannot be used; the message says why and what to do."""


def default_token_file() -> Path:
    """``$XDG_CONFIG_HOME/exo_panel/token`` (``~/.config/exo_panel/token``)."""
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "exo_panel" / "token"


def load_or_create_token(path: str | Path) -> tuple[str, bool]:
    """(token, created) of the token file ``path``, made if it does not exist (AccessError when it
    cannot be made or read, or others may read or write it)."""
    path = Path(path).expanduser()
    try:
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        mode = stat.S_IMODE(path.stat().st_mode)
        if mode & 0o077:
            raise AccessError(f"token file {path} is readable or writable by others (mode {mode:03o}): "
                              f"run 'chmod 600 {path}'") from None
        token = path.read_text().strip()
        if len(token) < 16:
            raise AccessError(f"token file {path} holds no token (shorter than 16 characters): delete it "
                              "and start the panel again to make a new one") from None
        return token, False
    except OSError as exc:
        raise AccessError(f"token file {path}: {exc.strerror}: give a writable path with -p token_file:=...") from None
    token = secrets.token_urlsafe(32)
    with os.fdopen(fd, "w") as f:
        f.write(token + "\n")
    return token, True


def bearer_ok(header: str | None, token: str) -> bool:
    """``header`` (an Authorization header) carries ``token`` as a bearer token."""
    if not header or not header.startswith("Bearer "):
        return False
    return hmac.compare_digest(header[len("Bearer "):].strip().encode(), token.encode())


def token_ok(candidate: str | None, token: str) -> bool:
    return isinstance(candidate, str) and hmac.compare_digest(candidate.encode(), token.encode())


def same_origin(origin: str | None, host: str | None) -> bool:
    """A request with ``Origin`` (None: not sent) is the panel's own page, reached at ``Host``."""
    if origin is None:
        return True
    if not host:
        return False
    parts = urlsplit(origin)
    return parts.scheme in ("http", "https") and parts.netloc.lower() == host.lower()


def is_loopback(host: str) -> bool:
    """``host`` (the address the panel is bound to) is reachable from this computer only."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False
