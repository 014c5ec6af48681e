"""Who may talk to the server: its host names, its own origin, its token (docs/getting-started.md).

One :class:`AccessPolicy` is shared by the two doors of the server, the API
(:class:`~quadavoid_app.api.middleware.SiteGuard`) and the viewer's gate
(:class:`~quadavoid_app.viewer.gate.ViewerGate`), so both refuse the same
requests with the same words:

- the ``Host`` header must be one of the server's own names (loopback names
  by default, more by configuration): a page that rebinds its own DNS name to
  127.0.0.1 still sends its own name, and is refused;
- a request that changes state (POST, PUT, PATCH, DELETE, or a websocket
  upgrade) and carries an ``Origin`` must come from the server's own origin,
  so a page of another site, or of another port here, cannot drive it (tools
  like curl send no ``Origin`` and pass);
- with a token, every request must present it, as ``Authorization: Bearer``
  or as the cookie that a link with ``?token=`` sets once.
"""

from __future__ import annotations

import hmac
import ipaddress
from collections.abc import Iterable
from dataclasses import dataclass, field
from http.cookies import CookieError, SimpleCookie
from urllib.parse import parse_qsl, urlencode

__all__ = ["AccessPolicy", "LOOPBACK_HOSTS", "TOKEN_COOKIE", "header", "host_name", "is_loopback"]

LOOPBACK_HOSTS = frozenset({"localhost", "127.0.0.1", "::1"})
"""The names a local server answers to."""
TOKEN_COOKIE = "quadavoid_token"
"""The cookie that carries the token for browsers (set by ``?token=``)."""
_CHANGING = frozenset({"POST", "PUT", "PATCH", "DELETE"})

Headers = Iterable[tuple[bytes, bytes]]
"""Request headers as ASGI gives them: (lower-case name, value) byte pairs."""


def host_name(host: str) -> str:
    """The name part of a ``Host`` header or ``host:port``, lower case, IPv6 without brackets."""
    host = host.strip().lower()
    if host.startswith("["):  # [::1]:8000
        return host[1:host.find("]")] if "]" in host else host
    if host.count(":") == 1:
        host = host.split(":", 1)[0]
    return host.rstrip(".")


def is_loopback(host: str) -> bool:
    """Is ``host`` (a name or address) one only this machine can reach?"""
    name = host_name(host)
    if name == "localhost":
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False


def header(headers: Headers, name: bytes) -> str | None:
    """The first value of header ``name`` (lower case), or None."""
    for k, v in headers:
        if k.lower() == name:
            return v.decode("latin-1")
    return None


@dataclass(frozen=True)
class AccessPolicy:
    """The server's rules for a request.

    Args:
        allowed_hosts: Names the server answers to; ``"*"`` among them turns the check off.
        token: The secret every request must present, or None for none.
    """

    allowed_hosts: frozenset[str] = LOOPBACK_HOSTS
    token: str | None = None
    any_host: bool = field(init=False, default=False)

    def __post_init__(self) -> None:
        hosts = frozenset(host_name(h) for h in self.allowed_hosts)
        object.__setattr__(self, "any_host", "*" in hosts)
        object.__setattr__(self, "allowed_hosts", hosts - {"*"})
        object.__setattr__(self, "token", self.token or None)

    @classmethod
    def for_server(cls, host: str, extra_hosts: Iterable[str] = (), token: str | None = None) -> AccessPolicy:
        """The policy of a server bound to ``host``: loopback names, ``host`` itself
        (unless a wildcard address) and ``extra_hosts``."""
        names = set(LOOPBACK_HOSTS) | {host_name(h) for h in extra_hosts}
        if host not in ("0.0.0.0", "::", ""):
            names.add(host_name(host))
        return cls(frozenset(names), token)

    def refusal(self, method: str, headers: Headers, query: str = "") -> tuple[int, str] | None:
        """Why this request must be refused, as (HTTP status, detail); None if it may pass."""
        headers = list(headers)
        host = header(headers, b"host") or ""
        if not self.any_host and host_name(host) not in self.allowed_hosts:
            return 400, (f"this server does not answer to the host name {host_name(host)!r} "
                         "(start it with --allowed-host to add a name)")
        origin = header(headers, b"origin")
        upgrade = (header(headers, b"upgrade") or "").lower() == "websocket"
        if origin is not None and (method.upper() in _CHANGING or upgrade):
            if origin.lower() not in (f"http://{host.lower()}", f"https://{host.lower()}"):
                return 403, (f"refused: a page of {origin!r} may not control this server, "
                             "only its own pages may")
        if self.token is not None and not self._has_token(headers, query):
            return 401, ("this server wants its token: open the link it printed at start, "
                         "or send 'Authorization: Bearer <token>'")
        return None

    def _has_token(self, headers: list[tuple[bytes, bytes]], query: str) -> bool:
        assert self.token is not None
        presented: list[str] = []
        auth = header(headers, b"authorization")
        if auth is not None:
            scheme, _, value = auth.partition(" ")
            if scheme.lower() == "bearer":
                presented.append(value.strip())
        for k, v in headers:
            if k.lower() == b"cookie":
                jar: SimpleCookie = SimpleCookie()
                try:
                    jar.load(v.decode("latin-1"))
                except CookieError:
                    continue
                if TOKEN_COOKIE in jar:
                    presented.append(jar[TOKEN_COOKIE].value)
        query_token = dict(parse_qsl(query)).get("token")
        if query_token is not None:
            presented.append(query_token)
        expected = self.token.encode()
        return any(hmac.compare_digest(p.encode(), expected) for p in presented)

    def cookie_redirect(self, method: str, path: str, query: str) -> tuple[str, str] | None:
        """For the banner's link (a GET with ``?token=``): where to send the browser and the
        ``Set-Cookie`` value that keeps the token; None for any other request."""
        if self.token is None or method.upper() != "GET":
            return None
        pairs = parse_qsl(query)
        if not any(k == "token" for k, _ in pairs):
            return None
        rest = [(k, v) for k, v in pairs if k != "token"]
        location = (path or "/") + (f"?{urlencode(rest)}" if rest else "")
        return location, f"{TOKEN_COOKIE}={self.token}; Path=/; HttpOnly; SameSite=Strict"
