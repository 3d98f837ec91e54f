"""The one-click link: the control token in the page's URL, ``http://127.0.0.1:8080/?token=…``.

The convention Jupyter made familiar: the terminal prints a link that carries the token, the
operator clicks it on their own machine and holds control at once; on another device the
token is typed into the page as before.

viser 1.1.1 gives the server no way to see a page's URL: its page opens the websocket at the
page's address with the query cut off (``getDefaultServerFromUrl`` in viser's ``App.tsx``), and
a ``ClientHandle`` carries no request or URL. So the server asks the page:

1. on connect, it sends the page a short script (viser's ``RunJavascriptMessage``, the message
   viser itself uses to load plotly.js) that copies ``?token=`` of ``window.location`` into the
   page's localStorage under a key of this connection only (an empty string when there is no
   token, so that nothing stale is read);
2. it reads that key back with viser's public ``ClientHandle.local_storage.get_item`` (which
   travels behind the script on the same ordered connection) and removes it.

What comes back is checked like a typed token (:class:`teachapp.webapp.access.ControlGate`:
constant-time, rate-limited). Anything that fails (an old page, storage blocked, a timeout)
leaves the page watching, with the token field to type into.
"""

from __future__ import annotations

import json
import urllib.parse
from typing import Any

LINK_PARAM = "token"  # the query parameter of the link
READ_TIMEOUT_S = 120.0  # [s] longest wait: the page answers once it has taken in the scene
# (a page without a GPU on a busy machine took from 5 s to over 30 s)
STORAGE_KEY = "teachapp-url-token-{client_id}"
VISER_STORAGE_PREFIX = "viser-user:"  # viser 1.1.1 stores local_storage keys under this prefix


def control_link(url: str, token_text: str) -> str:
    """The link that gives control in one click: ``url`` with ``?token=`` (URL-quoted)."""
    query = urllib.parse.urlencode({LINK_PARAM: token_text})
    return f"{url.rstrip('/')}/?{query}"


def read_url_token_js(client_id: int) -> str:
    """The script the page runs: its URL's token (or "") into this connection's key."""
    key = json.dumps(VISER_STORAGE_PREFIX + STORAGE_KEY.format(client_id=int(client_id)))
    param = json.dumps(LINK_PARAM)
    return (
        "try {"
        f" const t = new URLSearchParams(window.location.search).get({param});"
        f" window.localStorage.setItem({key}, t === null ? '' : t);"
        " } catch (e) {}"
    )


def token_from_url(client: Any, timeout_s: float = READ_TIMEOUT_S) -> str:
    """The token in the URL of ``client``'s page (a viser ``ClientHandle``), or "" when it has
    none or the page does not answer. Blocks up to ``timeout_s`` [s]: call it off viser's event
    loop (a plain ``on_client_connect`` callback runs on viser's thread pool)."""
    from viser import _messages

    key = STORAGE_KEY.format(client_id=int(client.client_id))
    try:
        client._websock_connection.queue_message(
            _messages.RunJavascriptMessage(source=read_url_token_js(client.client_id))
        )
        value = client.local_storage.get_item(key, timeout=timeout_s)
        client.local_storage.remove_item(key)
    except Exception:  # an older viser, storage blocked, the page gone or silent
        return ""
    return value if isinstance(value, str) else ""


__all__ = ["LINK_PARAM", "control_link", "read_url_token_js", "token_from_url"]
