"""Who may change the teleop page: every tab, or only the tabs that gave its token.

viser serves every tab the same controls and has no authentication of its own, so the
page checks, in each control's callback, which tab sent the change: with a token, a
tab that has not entered it (in its own "access token" field, which only that tab
sees) changes nothing — its input is put back, its gizmo drag undone — and its field
says the page is locked. The page's own code (``client_id`` None) is always allowed.
The token is compared in constant time (``hmac.compare_digest``).
"""

from __future__ import annotations

import hmac
import secrets
import threading
from typing import TYPE_CHECKING, Any

from ..exceptions import InvalidValueError

if TYPE_CHECKING:  # the command line imports this module without viser
    import viser

LOCKED = "**🔒 locked: enter the access token to change anything**"
UNLOCKED = "**🔓 unlocked**"


def new_token() -> str:
    """A random token: 16 bytes, URL-safe text."""
    return secrets.token_urlsafe(16)


class Access:
    """The page's access rule.

    Args:
        server: The page's viser server (each new tab gets its token field).
        token: The token a tab must enter, or None: every tab may change everything.
    """

    def __init__(self, server: viser.ViserServer, token: str | None):
        if token is not None and (not isinstance(token, str) or not token):
            raise InvalidValueError(f"token must be a non-empty string or None, got {token!r}")
        self.token = token
        self._allowed: set[int] = set()
        self._lock = threading.Lock()
        if token is not None:
            server.on_client_connect(self._ask)
            server.on_client_disconnect(self._forget)

    def allows(self, event: Any) -> bool:
        """Whether the tab behind a viser ``event`` may change the page."""
        client_id = getattr(event, "client_id", None)
        if self.token is None or client_id is None:
            return True
        with self._lock:
            return client_id in self._allowed

    def present(self, client_id: int, token: object) -> bool:
        """Let the tab ``client_id`` in if ``token`` is the page's; whether it is."""
        if self.token is None:
            return True
        ok = isinstance(token, str) and hmac.compare_digest(token.encode(), self.token.encode())
        if ok:
            with self._lock:
                self._allowed.add(client_id)
        return ok

    def _ask(self, client: viser.ClientHandle) -> None:
        """A new tab: its own token field, and a note that the page is locked."""
        field = client.gui.add_text("access token", initial_value="")
        note = client.gui.add_markdown(LOCKED)

        def check(event: Any) -> None:
            if self.present(client.client_id, field.value):
                note.content = UNLOCKED
                field.remove()
            else:
                note.content = f"{LOCKED} (that token is wrong)"

        field.on_update(check)

    def _forget(self, client: viser.ClientHandle) -> None:
        with self._lock:
            self._allowed.discard(client.client_id)
