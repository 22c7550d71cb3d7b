"""The explorer's web server: one :class:`~.app.ExplorerApp` per browser tab, served by Panel's
Tornado server on 127.0.0.1 unless a host is given."""

from __future__ import annotations

import signal
import threading

from .app import ExplorerApp
from .jobs import start_job_server
from .state import ExplorerInputs

__all__ = ["serve"]


def serve(inputs: ExplorerInputs | None = None, *, port: int = 5006, host: str = "127.0.0.1",
          show: bool = False, notice: str | None = None, ready=None, robot_source=None):
    """Serve the explorer at ``http://host:port/`` until interrupted (each browser tab gets its own
    :class:`ExplorerApp`). ``ready`` (optional) is called with the URL once the port is bound;
    ``show`` opens it in the user's browser.

    Parameters
    ----------
    inputs : ExplorerInputs, optional
        The gait every new tab starts from; default: the two-wave template's example.
    port : int
        TCP port to listen on.
    host : str
        Address to bind: ``127.0.0.1`` (default) serves this machine only; any other host also
        accepts connections from other machines (there is no password).
    show : bool
        Open the page in the user's browser once the server runs.
    notice : str, optional
        A first line for each page's notice box (see :class:`ExplorerApp`).
    ready : callable, optional
        Called as ``ready(url)`` once the port is bound, before the server loop starts.
    robot_source : tuple of (Robot, str), optional
        A robot file's robot and label for every page (see :class:`~.state.ExplorerState`).

    Returns
    -------
    bokeh.server.server.Server
        The stopped server, once the loop has ended.
    """
    import panel as pn

    def page():
        app = ExplorerApp(inputs, notice=notice, robot_source=robot_source)
        pn.state.on_session_destroyed(lambda ctx: app.cleanup())
        return app.layout

    local = host in ("127.0.0.1", "localhost", "::1")
    origins = [f"localhost:{port}", f"127.0.0.1:{port}"] + ([] if local else [f"{host}:{port}", "*"])
    url = f"http://{'[::1]' if host == '::1' else host}:{port}/"
    ours = signal.getsignal(signal.SIGINT)
    server = pn.serve({"/": page}, port=port, address=host, show=False, title="omegaturn explorer",
                      websocket_origin=origins, start=False, verbose=False, print_url=False)
    # Panel's handler only schedules the loop's stop, which waits for what runs (a page being
    # built: 1.6-3.5 s measured); the command line's raises KeyboardInterrupt there and then
    if ours is not None and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, ours)
    start_job_server()  # the job processes' fork server warms up while the first page loads
    if ready is not None:
        ready(url)
    server.start()
    if show:
        server.io_loop.add_callback(server.show, "/")
    try:
        server.io_loop.start()
    except KeyboardInterrupt:  # Ctrl-C is how the explorer stops
        from .._signals import handled
        handled()
    finally:
        server.stop()
    return server
