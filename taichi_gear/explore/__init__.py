"""``taichi-gear explore``: a local web page that shows a map or sweep file and inspects any
of its points in a click (docs/EXPLORE.md). Needs Bokeh (``./bootstrap explore``);
importing this package does not import it. May import everything but the CLI."""

from .session import RequestError, Source, open_source

__all__ = ["RequestError", "Source", "open_source", "serve"]


def serve(*args, **kwargs):
    """:func:`taichi_gear.explore.server.serve`."""
    from .server import serve as _serve

    return _serve(*args, **kwargs)
