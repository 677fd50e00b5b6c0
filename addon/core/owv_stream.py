"""The ``.owv`` container: magic, version, then CRC-checked chunks (format in docs/owv-format.md).

Every chunk is ``type (4 ASCII bytes) | length (u32 LE) | payload | CRC-32 (u32 LE) of type +
payload``. Readers never trust a field: lengths are checked against what is left of the
stream before anything is sliced or allocated.
"""

import struct
import zlib

MAGIC = b"OWV\x00"
VERSION = 20  # 2: compact MESH chunk, sequence streams; 3: MESH positions across levels, HNDL; 4: MESH fans;
# 5: sequence predictors on smoothed layer differences (SEQH smoothing byte); 6: Huffman-coded triples;
# 7: MESH connectivity as Edgebreaker symbols; 8: a sequence's MESH without positions (no image layer);
# 9: MODL chunks carry the trained wavelet network and the rotations' start; 10: quantized predictor coefficients;
# 11: intra layers as parallelogram-predicted integer positions; 12: handle offsets interpolated (FRAM flag 64);
# 13: integer blocks of zero-triple runs, interpolated handle offsets in half steps;
# 14: integer blocks with varint lengths, their Rice and Huffman codes' bit counts implied by their ends;
# 15: HNDL may list the edited and the interpolated layers' handles apart; 16: FRAM layers may scale the step (flag 128);
# 17: a compact FRAM head, inter layers' vertex residuals in codes learned from the layers before,
# MESH symbols' coding named (Huffman-coded threes) and neighbour walk orders, HNDL lists as Rice-coded gaps;
# 18: inter layers' vertex ints may be sent against a weighted mean of their earlier neighbours';
# 19: those ints in codes learned from the group's earlier blocks of them;
# 20: inter layers' vertex ints in Rice codes by their vertices' class of activity in the group's earlier layers
READABLE = tuple(range(4, VERSION + 1))  # streams of every version from 4 on still decode exactly as they did
MAX_CHUNK = 1 << 30


class OwvError(ValueError):
    """A stream that cannot be decoded; the message says what is wrong and where."""


def chunk(kind, payload):
    """One chunk as bytes."""
    kind = kind.encode("ascii")
    return kind + struct.pack("<I", len(payload)) + payload + struct.pack("<I", zlib.crc32(kind + payload))


def header_bytes():
    return MAGIC + struct.pack("<H", VERSION)


def version_of(data):
    """The format version a stream's first 6 bytes name (the caller checks the magic)."""
    return struct.unpack_from("<H", data, 4)[0]


def read_chunks(data):
    """Parse a stream into ``[(kind, payload, end offset)]``, checking magic, version and CRCs.

    A stream cut at a chunk boundary is valid (progressive prefixes); one cut inside a chunk,
    or with a bad CRC, raises :class:`OwvError`.
    """
    data = bytes(data)
    if len(data) < 6 or data[:4] != MAGIC:
        raise OwvError("not an OctaWave stream (bad magic number)")
    version = version_of(data)
    if version not in READABLE:
        raise OwvError(f"unsupported .owv version {version} (this reader knows versions "
                       f"{', '.join(map(str, READABLE))})")
    chunks, offset = [], 6
    while offset < len(data):
        if len(data) - offset < 12:
            raise OwvError(f"stream truncated inside a chunk header at byte {offset}")
        kind = data[offset:offset + 4]
        (length,) = struct.unpack_from("<I", data, offset + 4)
        if length > MAX_CHUNK or offset + 12 + length > len(data):
            raise OwvError(f"chunk at byte {offset} claims {length} bytes but the stream has "
                           f"{max(len(data) - offset - 12, 0)} left (truncated or corrupted)")
        payload = data[offset + 8:offset + 8 + length]
        (crc,) = struct.unpack_from("<I", data, offset + 8 + length)
        if zlib.crc32(kind + payload) != crc:
            raise OwvError(f"CRC mismatch in chunk at byte {offset} (corrupted stream)")
        try:
            name = kind.decode("ascii")
        except UnicodeDecodeError:
            raise OwvError(f"chunk at byte {offset} has an invalid type") from None
        offset += 12 + length
        chunks.append((name, payload, offset))
    return chunks


class Reader:
    """Bounds-checked little-endian reads from one chunk payload."""

    def __init__(self, payload, what):
        self.data, self.offset, self.what = payload, 0, what

    def take(self, count):
        if count < 0 or self.offset + count > len(self.data):
            raise OwvError(f"{self.what} chunk is too short")
        part = self.data[self.offset:self.offset + count]
        self.offset += count
        return part

    def unpack(self, fmt):
        return struct.unpack(fmt, self.take(struct.calcsize(fmt)))

    def blob(self):
        (length,) = self.unpack("<I")
        return self.take(length)

    def varint(self):
        """An unsigned LEB128 int of at most 5 bytes (a chunk's lengths fit 32 bits), in its shortest form."""
        value = 0
        for position in range(5):
            (byte,) = self.take(1)
            value |= (byte & 0x7F) << 7 * position
            if byte < 0x80:
                if byte == 0 and position:
                    raise OwvError(f"{self.what} chunk has a varint with a needless zero byte")
                return value
        raise OwvError(f"{self.what} chunk has a varint longer than 5 bytes")

    def block(self):
        """An integer block's bytes (kind byte, varint length, payload; format version 14), undecoded."""
        start = self.offset
        self.take(1)
        self.take(self.varint())
        return self.data[start:self.offset]
