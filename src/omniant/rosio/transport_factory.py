"""``open_transport(name, **options)``: a transport by name (``"inprocess"``, ``"zenoh"``, ``"dds"``).

An unknown name or a missing optional package raises :class:`~omniant.rosio.transport.TransportError`
with a one-line message. Kept apart from ``transport`` (the interface and the in-process transport)
because it imports the Zenoh and DDS transports, which import ``transport``: no module cycle.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Final

from omniant.core.config import suggest
from omniant.rosio.transport import InProcessTransport, Transport, TransportError

__all__ = ["TRANSPORTS", "open_transport"]


def _open_inprocess(**options: object) -> Transport:
    if options:
        raise TransportError(f"transport 'inprocess' takes no options, got {sorted(options)}")
    return InProcessTransport()


def _open_zenoh(**options: object) -> Transport:
    try:
        from omniant.rosio.zenoh_transport import ZenohTransport
    except ImportError as exc:
        raise TransportError(
            f"transport 'zenoh' needs the eclipse-zenoh package ({exc}): pip install 'omniant[zenoh]'"
        ) from None
    try:
        return ZenohTransport(**options)  # type: ignore[arg-type]
    except TypeError as exc:
        raise TransportError(f"transport 'zenoh': {exc}") from None


def _open_dds(**options: object) -> Transport:
    try:
        from omniant.rosio.dds_transport import DdsTransport
    except ImportError as exc:
        raise TransportError(
            f"transport 'dds' needs the cyclonedds package ({exc}): pip install 'omniant[dds]' "
            "(x86-64 and macOS wheels only; on a Raspberry Pi use --transport zenoh)"
        ) from None
    try:
        return DdsTransport(**options)  # type: ignore[arg-type]
    except TypeError as exc:
        raise TransportError(f"transport 'dds': {exc}") from None


TRANSPORTS: Final[dict[str, Callable[..., Transport]]] = {
    "inprocess": _open_inprocess,
    "zenoh": _open_zenoh,
    "dds": _open_dds,
}
"""Transport factories by name; ``open_transport`` looks names up here."""


def open_transport(name: str = "inprocess", **options: object) -> Transport:
    """The transport called ``name`` (``"inprocess"``, ``"zenoh"`` or ``"dds"``) built with ``options``."""
    factory = TRANSPORTS.get(name)
    if factory is None:
        raise TransportError(
            f"unknown transport {name!r}{suggest(name, TRANSPORTS)}; have {sorted(TRANSPORTS)}"
        )
    return factory(**options)
