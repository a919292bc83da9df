"""Video frames finished and encoded on a thread of their own, beside the renderer.

The thread that drives MuJoCo's rasteriser (llvmpipe on a CPU) should not
wait for the encoder: imageio-ffmpeg writes each frame into ffmpeg's stdin,
a 64 KiB pipe, so a write blocks until ffmpeg has taken the whole frame.
Here frames travel in a few preallocated slots: the caller takes a free
slot, renders into it and submits it; a worker thread finishes the frame
(captions, charts, tiles into the grid: work that needs no GL context),
hands it to the writer and frees the slot. MuJoCo's ``mjr_render`` and
``mjr_readPixels`` and the pipe's write release the GIL, so the two
threads run at once; no frame is copied on the renderer's side.

An error of the encoder on the worker (it died, the disk is full) is
raised in the caller, at its next :meth:`FrameEncoder.slot` or at
:meth:`FrameEncoder.close`, as one line (an error in drawing a frame's
captions or charts, a bug, as it is, with its traceback); an error in the caller ends the
worker (:meth:`FrameEncoder.abort`, which the context manager calls).
"""

from __future__ import annotations

import queue
import threading

from ..errors import UsageError

#: Slots in flight: one being rendered, one being finished and encoded,
#: one waiting between them (absorbs the two sides' jitter).
SLOTS = 3

_END = object()  # work queue: no more frames
_FAILED = object()  # free queue: the worker stopped on an error


class EncodeError(UsageError):
    """The video encoder failed (exit status 2, one line)."""


def _one_line(exc: BaseException) -> str:
    lines = [line for line in str(exc).strip().splitlines() if line.strip()]
    return lines[0][:200] if lines else type(exc).__name__


class FrameEncoder:
    """Feed a video writer from a worker thread.

    The writer is closed by :meth:`close` or :meth:`abort`.

    Parameters
    ----------
    writer : imageio writer
        Its ``append_data`` takes (h, w, 3) uint8 frames.
    slots : sequence
        The preallocated frame buffers, whatever the caller renders into.
    finish : callable
        ``finish(slot, index)`` runs on the worker and returns the frame (an
        (h, w, 3) uint8 array, done with when ``append_data`` returns: the
        slot is reused) to encode.
    """

    def __init__(self, writer, slots, finish):
        self._writer, self._finish = writer, finish
        self._free: queue.Queue = queue.Queue()
        for slot in slots:
            self._free.put(slot)
        self._work: queue.Queue = queue.Queue()
        self._error: BaseException | None = None
        self._encoding = False  # whether the worker is in the writer (else in ``finish``)
        self._aborted = False
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="crane-mj video encoder", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            while True:
                item = self._work.get()
                if item is _END or self._aborted:
                    return
                slot, index = item
                self._encoding = False
                frame = self._finish(slot, index)
                self._encoding = True
                self._writer.append_data(frame)
                self._free.put(slot)
        except BaseException as exc:  # noqa: BLE001 - whatever stopped the worker is the caller's error
            self._error = exc
            self._free.put(_FAILED)  # wake a caller waiting for a slot

    def _raise(self):
        exc = self._error
        if not self._encoding:  # the frame's own drawing (captions, charts) failed: a bug, raised as it is
            raise exc
        raise EncodeError(f"encoding the video failed: {_one_line(exc)}") from exc

    def slot(self):
        """A free slot to render into; waits while all are in flight.

        Returns
        -------
        object
            One of the slots given.

        Raises
        ------
        Exception
            The worker's error, if it failed.
        """
        if self._error is not None:
            self._raise()
        slot = self._free.get()
        if slot is _FAILED:
            self._raise()
        return slot

    def submit(self, slot, index: int) -> None:
        """Queue a slot, rendered, as a frame.

        Parameters
        ----------
        slot : object
            From :meth:`slot`.
        index : int
            The frame's number.
        """
        self._work.put((slot, index))

    def close(self) -> None:
        """Wait for the queued frames to be encoded, then close the writer.

        Raises
        ------
        Exception
            The worker's error, if any (the writer closed all the same).
        """
        self._closed = True
        self._work.put(_END)
        self._thread.join()
        if self._error is not None:
            self._close_writer(quiet=True)
            self._raise()
        self._close_writer()

    def abort(self) -> None:
        """Drop the frames not yet encoded, stop the worker and close the writer."""
        if self._closed:
            return
        self._closed = self._aborted = True
        self._work.put(_END)
        self._thread.join()
        self._close_writer(quiet=True)

    def _close_writer(self, quiet: bool = False) -> None:
        try:
            self._writer.close()
        except Exception as exc:  # noqa: BLE001 - quiet: an error already on its way to the caller comes first
            if not quiet:
                raise EncodeError(f"encoding the video failed: {_one_line(exc)}") from exc

    def __enter__(self) -> FrameEncoder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
