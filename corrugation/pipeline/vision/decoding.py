"""Image files decoded within budgets: sized from their header before any decode.

OpenCV allocates a whole frame from the size a header declares, before it reads
the pixels; its own limit is 1 Gpx (``CV_IO_MAX_IMAGE_PIXELS``), and a
run-length-encoded frame of 25 MB once took 6 GB. So before OpenCV sees a file:

1. the file is checked by :mod:`corrugation.pipeline.inputs` (a regular file of at
   most :data:`~corrugation.pipeline.inputs.MAX_INPUT_BYTES`);
2. its first bytes name the decoder OpenCV would pick (:data:`SIGNATURES`, OpenCV's
   own signatures); a format OpenCV reads but this module cannot size from its
   header (Radiance HDR, PAM) is refused, and so is anything OpenCV would not read;
3. Pillow parses the header of that same format only (``Image.open(...,
   formats=[...])``, which reads no pixels), so the size is the one OpenCV will
   find; it must be at most :data:`MAX_DECODED_PIXELS`.

Every refusal is a ``ValueError`` with one line: the detector turns it into a
failed frame (``unreadable: ...``), ``calibrate`` into exit 2.
"""

import io
import pathlib
import struct

import cv2
import numpy as np
from PIL import Image, UnidentifiedImageError

from corrugation.display import exception_line
from corrugation.pipeline import inputs

#: Most pixels a decoded frame may have [px]: 50 Mpx, above a 48 Mpx phone photo
#: (8064 x 6048) and six times a 4K camera frame (8.3 Mpx). Decoded, that is at
#: most 50 MB grey (the detector) or 150 MB in colour (``calibrate``, the
#: evidence frames).
MAX_DECODED_PIXELS = 50_000_000

#: First bytes of each format OpenCV decodes, as its decoders check them, with the
#: name Pillow gives the format (None: Pillow cannot size it, so it is refused) and
#: a description for messages.
SIGNATURES = (
    ((b"\xff\xd8\xff",), "JPEG", "JPEG"),
    ((b"\x89PNG\r\n\x1a\n",), "PNG", "PNG"),
    ((b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+"), "TIFF", "TIFF"),
    ((b"BM",), "BMP", "BMP"),
    ((b"GIF87a", b"GIF89a"), "GIF", "GIF"),
    ((b"\x59\xa6\x6a\x95",), "SUN", "Sun raster"),
    ((b"\x00\x00\x00\x0cjP  \r\n\x87\n", b"\xff\x4f\xff\x51"), "JPEG2000", "JPEG 2000"),
    ((b"P1", b"P2", b"P3", b"P4", b"P5", b"P6", b"Pf"), "PPM", "PBM/PGM/PPM"),
    ((b"PF",), None, "colour PFM"),  # Pillow reads grey PFM only
    ((b"P7",), None, "PAM"),
    ((b"#?RADIANCE", b"#?RGBE"), None, "Radiance HDR"),  # run-length encoded floats
)
#: What Pillow's header parsers raise on a malformed or cut header.
HEADER_ERRORS = (OSError, SyntaxError, ValueError, EOFError, struct.error, IndexError,
                 KeyError, TypeError, ZeroDivisionError)


def decoder_format(head):
    """The format OpenCV would decode ``head`` (the first bytes of a file) as.

    Parameters
    ----------
    head : bytes

    Returns
    -------
    tuple
        (Pillow's name of the format, or None when it cannot be sized; a
        description for messages), or (None, None) when no decoder would read it.
    """
    if head[:4] == b"RIFF" and head[8:12] == b"WEBP":
        return "WEBP", "WebP"
    if head[4:8] == b"ftyp" and head[8:12] in (b"avif", b"avis"):
        return "AVIF", "AVIF"
    for prefixes, name, description in SIGNATURES:
        if head.startswith(prefixes):
            return name, description
    return None, None


def image_size(data, *, max_pixels=MAX_DECODED_PIXELS):
    """Format and size of an encoded image, from its header only.

    Parameters
    ----------
    data : bytes
        The file's bytes.
    max_pixels : int
        The pixel budget [px].

    Returns
    -------
    tuple
        (format, (width, height) [px]).

    Raises
    ------
    ValueError
        One line: not an image OpenCV reads, a format whose size cannot be read
        before decoding, an unreadable header, or more pixels than ``max_pixels``.
    """
    name, description = decoder_format(data[:64])
    if name is None and description is None:
        raise ValueError("not a readable image")
    if name is None:
        raise ValueError(f"a {description} image, a format whose size cannot be read "
                         f"before decoding: not decoded")
    return name, _header_size(data, name, max_pixels)


def _header_size(data, name, max_pixels):
    try:
        with Image.open(io.BytesIO(data), formats=[name]) as image:
            width, height = image.size
    except Image.DecompressionBombError as exc:
        width = height = None  # over Pillow's own limit: over ours too
        declared = str(exc)
    except UnidentifiedImageError:
        raise ValueError(f"unreadable {name} header (not one Pillow can parse)") from None
    except HEADER_ERRORS as exc:
        raise ValueError(f"unreadable {name} header ({exception_line(exc)})") from None
    else:
        declared = f"{width} x {height} px"
    if width is None or width * height > max_pixels:
        raise ValueError(f"declared image size too large, a possible decompression bomb "
                         f"({declared}; the budget is {max_pixels / 1e6:g} Mpx): not "
                         f"decoded")
    return width, height


def read_image(path, flags, *, reduce=None):
    """Decode an image file with OpenCV once it is checked and sized.

    Parameters
    ----------
    path : str or pathlib.Path
        The file.
    flags : int
        ``cv2.imdecode`` flags for a full-size decode (``cv2.IMREAD_GRAYSCALE``,
        ``cv2.IMREAD_COLOR``).
    reduce : callable, optional
        Called with (format, (width, height)); returns the flags to decode with
        instead (a reduced JPEG decode).

    Returns
    -------
    tuple
        (image, format, (width, height) [px] as declared).

    Raises
    ------
    ValueError
        One line: why the file is not read or not decoded.
    """
    path = pathlib.Path(path)
    reason = inputs.refusal(path, max_bytes=inputs.MAX_INPUT_BYTES)
    if reason:
        raise ValueError(reason)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ValueError(f"cannot read {path}: {exc.strerror or exc}") from None
    if not data:
        raise ValueError("empty file")
    # Pillow sizes the very bytes OpenCV then decodes (no second read of the file).
    name, size = image_size(data)
    if reduce is not None:
        flags = reduce(name, size)
    try:
        image = cv2.imdecode(np.frombuffer(data, np.uint8), flags)
    except cv2.error as exc:
        raise ValueError(f"not a readable image ({exception_line(exc)})") from None
    if image is None:
        raise ValueError("not a readable image")
    return image, name, size

