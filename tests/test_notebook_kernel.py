"""The notebooks' kernel answers every request, even one that arrives while it sends a reply.

ipykernel 7.0 to 7.3 wrote each shell reply straight onto the socket it also reads requests from,
behind the back of the event loop that watches that socket.  A request arriving in that instant was
left unread, and so was everything after it from the same connection, until another connection
came: the kernel sat idle.  In the notebooks this is a slider that moves but never redraws (its new
value, or the picture's own echo before it, was the request left unread), or a run-all whose cells
never start.  ``tests/test_widgets_in_browser.py`` met it in one run in five to ten; this test meets it
within a few hundred request pairs, in seconds.  ipykernel 7.4 sends replies through the event loop.
"""

from __future__ import annotations

import queue
import random
import time

import pytest

PAIRS = 1500  # ipykernel 7.1 failed 9 tries of 9 here, after 150 to 390 pairs where counted
REPLY_S = 10  # a reply to "pass" or to kernel_info comes in milliseconds


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_a_request_sent_while_the_kernel_replies_is_answered(tmp_path, monkeypatch):
    ipykernel = pytest.importorskip("ipykernel")
    manager = pytest.importorskip("jupyter_client.manager")
    # The kernel's connection file and IPython profile in the temporary folder, not the developer's home.
    monkeypatch.setenv("JUPYTER_RUNTIME_DIR", str(tmp_path / "runtime"))
    monkeypatch.setenv("IPYTHONDIR", str(tmp_path / "ipython"))
    kernel, client = manager.start_new_kernel(kernel_name="python3")
    try:
        rng = random.Random(0)
        for pair in range(PAIRS):
            # A cell, then a second request a moment later: it lands while the kernel sends the cell's reply.
            sent = {client.execute("pass", store_history=False)}
            time.sleep(rng.random() * 0.002)  # spread the second request over the reply's sending
            sent.add(client.kernel_info())
            deadline = time.monotonic() + REPLY_S
            while sent and time.monotonic() < deadline:
                try:
                    reply = client.get_shell_msg(timeout=max(0.01, deadline - time.monotonic()))
                except queue.Empty:
                    break
                sent.discard(reply["parent_header"].get("msg_id"))
            assert not sent, (
                f"pair {pair + 1}: the kernel never answered {len(sent)} of its 2 requests within {REPLY_S} s; "
                f"the kernel left a request unread (ipykernel {ipykernel.__version__}; 7.0 to 7.3 do this: "
                "pip install 'ipykernel>=7.4')")
    finally:
        client.stop_channels()
        kernel.shutdown_kernel(now=True)
