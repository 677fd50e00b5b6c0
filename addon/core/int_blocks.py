"""Integer blocks: signed ints (k,) ↔ the shortest of the codings a stream's format allows.

A block is a kind byte, the payload's length (a varint, unless the block ends its chunk) and
the payload: raw LZMA2 of the narrowest little-endian array (kinds 1, 2, 4), a Rice code of
the zigzagged values (16), a Huffman code of triples (32), runs of zero triples (33), those
runs in codes learned from the layers before (34), or Rice codes by each vertex's class of
activity (35). ``docs/owv-format.md`` specifies each byte; the unpackers treat every byte as
untrusted and raise :class:`OwvError`.
"""

import numpy as np

from . import huffman, owv_stream, rice, varint
from .owv_stream import OwvError, Reader


RICE = 0x10  # kind byte of a Rice-coded block; 1, 2, 4 are LZMA blocks of that integer width
TRIPLES = 0x20  # kind byte of a block of Huffman-coded triples (format version 6)
GROUP, _RADIUS = 3, 1  # values per Huffman symbol, and the largest magnitude it spells out
_BASE = 2 * _RADIUS + 1  # values a symbol's digit spells out
ESCAPE = _BASE ** GROUP  # the symbol of a triple with a larger value (27)
RUNS = 0x21  # kind byte of a block of zero-triple runs and the triples between them (format version 13)
LEARNED_RUNS = 0x22  # kind byte of a block of runs in codes learned from the layers before (format version 17)
BY_ACTIVITY = 0x23  # kind byte of vertex ints in Rice codes by their vertices' class of activity (format version 20)
PLAIN_KINDS = frozenset((1, 2, 4, RICE))
_RUN_BLOCKS = 13  # the first format version whose integer blocks may be runs
_COMPACT_BLOCKS = 14  # the first whose blocks send varint lengths and leave their codes' bit counts implied
LEARNED_RUN_CAP = 24  # runs of this many zero triples or more take the learned run code's escape symbol
ACTIVITY_LAYERS = 3  # the group's last blocks of vertex ints whose magnitudes make a vertex's activity
ACTIVITY_CLASSES = 8  # the classes of equal size, by activity, each with its Rice parameter in a block by activity


def block_kinds(version):
    """The integer-block kinds a stream of format ``version`` may hold."""
    return PLAIN_KINDS | ({TRIPLES} if version >= 6 else set()) | ({RUNS} if version >= _RUN_BLOCKS else set())


def block(kind, packed, last=False):
    """An integer block: its kind byte, the payload's length as a varint (unless the block is
    the ``last`` of its chunk, which implies it; format version 17), the payload."""
    return bytes([kind]) + (b"" if last else varint.encode([len(packed)])) + packed


def pack_ints(values, kinds=block_kinds(owv_stream.VERSION), escapes=PLAIN_KINDS, learned=None, last=False,
              activity=None):
    """Signed ints (k,) → an integer block (:func:`block`) of whichever of ``kinds`` (Rice
    always among them) is smallest: raw LZMA2 of the narrowest little-endian array, a Rice
    code of the zigzagged values, or (k a multiple of 3) a Huffman code of the triples
    (:func:`pack_huffman`) or the runs of zero triples (:func:`pack_runs`), or those runs in
    the codes ``learned`` (:class:`LearnedCodes`, None: not tried) gives (:func:`pack_learned`),
    or in Rice codes by the classes of the :class:`Activity` ``activity`` (None: not tried;
    :func:`pack_by_activity`).
    ``escapes``: the kinds a Huffman block's escaped triples may take; ``last``: see :func:`block`."""
    values = np.asarray(values, dtype=np.int64).ravel()
    peak = int(np.abs(values).max()) if values.size else 0
    width = 1 if peak < 2 ** 7 else 2 if peak < 2 ** 15 else 4
    if peak >= 2 ** 31:
        raise ValueError("a quantized value does not fit 32 bits; the quantizer step is far too small")
    packed = varint.pack(values.astype(f"<i{width}").tobytes(), width) if width in kinds else None
    zigzagged = varint.zigzag(values)
    k, bits = rice.best_k(zigzagged)
    if packed is None or bits // 8 + 3 < len(packed):  # its k byte and up to 2 bytes of padding bound it
        width, packed = RICE, rice.encode(zigzagged, k)
    # a Huffman block spends at least a bit per triple, its code lengths and an escapes block
    if TRIPLES in kinds and values.size % GROUP == 0 and values.size / GROUP / 8 + 17 < len(packed):
        coded = pack_huffman(values, escapes)
        if len(coded) < len(packed):
            width, packed = TRIPLES, coded
    if RUNS in kinds and values.size % GROUP == 0:
        coded = pack_runs(values)
        if coded is not None and len(coded) < len(packed):
            width, packed = RUNS, coded
    if learned is not None and values.size % GROUP == 0:
        coded = pack_learned(values, learned)
        if len(coded) < len(packed):
            width, packed = LEARNED_RUNS, coded
    if activity is not None and values.size % GROUP == 0:
        coded = pack_by_activity(values, activity.classes(values.size // GROUP), len(packed))
        if coded is not None:
            width, packed = BY_ACTIVITY, coded
    return block(width, packed, last)


def _triple_symbols(t):
    """Triples (m, 3) → (their Huffman symbols (m,): 0…26 for values in −1…1, ``ESCAPE`` for
    any other, and which are escaped (m,))."""
    escaped = (np.abs(t) > _RADIUS).any(axis=1)
    digits = np.where(escaped[:, None], 0, t + _RADIUS)
    return np.where(escaped, ESCAPE, digits @ _BASE ** np.arange(GROUP - 1, -1, -1)), escaped


def _symbol_triples(symbols):
    """Inverse of :func:`_triple_symbols` for the triples it spells out (escaped ones: zeros)."""
    return np.where((symbols == ESCAPE)[:, None], 0,
                    symbols[:, None] // _BASE ** np.arange(GROUP - 1, -1, -1) % _BASE - _RADIUS)


def _runs_of(values):
    """``values`` (3m,) → (the indices (j,) of its nonzero triples, the runs (j,) of zero
    triples before each)."""
    kept = np.flatnonzero(values.reshape(-1, GROUP).any(axis=1))
    return kept, np.diff(kept, prepend=-1) - 1


class LearnedCodes:
    """Huffman codes for a layer's vertex residuals, learned from the layers coded before it
    (format version 17): the counts of the run lengths (``LEARNED_RUN_CAP`` and more: one
    escape symbol) and of the nonzero triples' symbols in the vertex residuals of the inter
    layers of its group coded at the same step, each count plus one so that every symbol has
    a code. Encoder and decoder keep the same counts, so a block in these codes sends no table.
    From version 19 a second set counts the ints sent against the neighbours' apart
    (`sequence_codec._learned_codes`): cow 30,673 → 30,578 bytes at Draco 8-bit's psnr, cactus 24,339 →
    24,193 at 10-bit's, under rate control.

    A group's residuals keep much the same statistics layer to layer, and a table per block
    cost the elastic cow's at Draco 8-bit's psnr 14 bytes of every 340 (its runs' Rice codes
    3,630 bytes against 2,963 of entropy, its triples' Huffman codes 4,013 against 3,268)."""

    def __init__(self):
        self.runs = np.zeros(LEARNED_RUN_CAP + 1, dtype=np.int64)
        self.triples = np.zeros(ESCAPE + 1, dtype=np.int64)
        self._lengths = None

    def add(self, values):
        """Count a coded layer's vertex residual ints (3n,)."""
        values = np.asarray(values).ravel()
        kept, runs = _runs_of(values)
        self.runs += np.bincount(np.minimum(runs, LEARNED_RUN_CAP), minlength=LEARNED_RUN_CAP + 1)
        symbols, _ = _triple_symbols(values.reshape(-1, GROUP)[kept])
        self.triples += np.bincount(symbols, minlength=ESCAPE + 1)
        self._lengths = None

    def lengths(self):
        """The code lengths (LEARNED_RUN_CAP + 1,) of the runs and (28,) of the triples."""
        if self._lengths is None:
            self._lengths = huffman.code_lengths(self.runs + 1), huffman.code_lengths(self.triples + 1)
        return self._lengths


def pack_learned(values, learned):
    """The runs of zero triples of ``values`` (3m,) and the triples between them in the codes
    of ``learned``. Layout: the count j of nonzero triples (varint), the escaped triples' integer
    block, the block of the escaped runs less ``LEARNED_RUN_CAP``, the triples' codes' length
    (varint), their codes (MSB first, zero-padded to a byte), then the runs' codes to the
    block's end."""
    t = values.reshape(-1, GROUP)
    kept, runs = _runs_of(values)
    symbols, escaped = _triple_symbols(t[kept])
    run_lengths, triple_lengths = learned.lengths()
    _, triple_codes = huffman.encode(symbols, triple_lengths)
    _, run_codes = huffman.encode(np.minimum(runs, LEARNED_RUN_CAP), run_lengths)
    return (varint.encode([len(kept)]) + pack_ints(t[kept][escaped], PLAIN_KINDS)
            + pack_ints(runs[runs >= LEARNED_RUN_CAP] - LEARNED_RUN_CAP, PLAIN_KINDS)
            + varint.encode([len(triple_codes)]) + triple_codes + run_codes)


class Activity:
    """Each vertex's activity in its group (format version 20): the sum of the magnitudes of its
    ints, as sent, in the group's last ``ACTIVITY_LAYERS`` blocks of vertex ints (any step, any
    kind), which encoder and decoder both keep.

    Where a temporal prediction misses stays much the same from layer to layer (the cow's jiggling
    belly), so one code for a whole layer's ints fits none of its vertices well. At gltfpack's
    psnr the elastic cow's activity correlates with the next layer's magnitudes at 0.45–0.61;
    format 19's inter vertex ints there take 115,348 bytes as Rice codes with a k per class of
    eight by activity, against 122,175 in their blocks, and under rate control its stream goes
    148,526 → 141,655 bytes."""

    def __init__(self):
        self.recent = []  # the last blocks' (n,) sums of |ints| per vertex, oldest first
        self._classes = None

    def add(self, sent):
        """Take a coded layer's vertex ints (n, 3) as sent (against their neighbours' or not)."""
        self.recent = (self.recent + [np.abs(sent).reshape(-1, GROUP).sum(axis=1)])[-ACTIVITY_LAYERS:]
        self._classes = None

    def classes(self, n):
        """The class (n,) of each of ``n`` vertices, ``⌊rank · ACTIVITY_CLASSES / n⌋`` by their
        rank in activity (lowest first, ties by index); None before the group's first block or for
        fewer than ``ACTIVITY_CLASSES`` vertices."""
        if not self.recent or n < ACTIVITY_CLASSES or len(self.recent[0]) != n:
            return None
        if self._classes is None:
            order = np.argsort(sum(self.recent), kind="stable")
            self._classes = np.empty(n, dtype=np.int64)
            self._classes[order] = np.arange(n) * ACTIVITY_CLASSES // n
        return self._classes


def pack_by_activity(values, classes, limit):
    """The zigzagged ``values`` (3n,) as a Rice code whose ``k`` is that of their vertex's class
    in ``classes`` (n,), each class's best: ``ACTIVITY_CLASSES`` bytes of k, then
    :func:`rice.encode_widths`'s streams, in vertex order. None without ``classes`` or unless
    shorter than ``limit`` bytes."""
    if classes is None:
        return None
    zigzagged = varint.zigzag(values)
    by_value = np.repeat(classes, GROUP)
    best = [rice.best_k(zigzagged[by_value == c]) for c in range(ACTIVITY_CLASSES)]
    ks = np.array([k for k, _ in best], dtype=np.int64)
    remainder_bits = int(ks[by_value].sum())
    unary_bits = sum(bits for _, bits in best) - remainder_bits
    if ACTIVITY_CLASSES + (unary_bits + 7) // 8 + (remainder_bits + 7) // 8 >= limit:
        return None
    return bytes(ks.astype(np.uint8)) + rice.encode_widths(zigzagged, ks[by_value])


def pack_huffman(values, escapes=PLAIN_KINDS):
    """Each triple of consecutive values (a vertex's or coefficient's x, y, z) as one
    canonical Huffman symbol: the 27 triples of values in −1…1, and an escape whose triples
    follow as an integer block of their own.

    LZMA's fast-adapting bit models and Rice's whole bits both stay far above the entropy of
    quantized residuals; a static code over whole triples comes within a few percent of it
    (elastic cow's vertex residuals at Draco 8-bit's psnr: order-0 entropy 32.6 KB, LZMA
    42.5 KB, triples 33.8 KB; a radius of 2, or single values within ±7, gained < 0.2 % at
    finer steps). Layout: 14 bytes of 4-bit code lengths (two symbols per byte, high nibble
    first), the escaped triples' block, then the codes (MSB first, zero-padded to a byte) to
    the block's end, which implies their bit count (before format version 14: a u32 bit count
    and the codes came before the escapes)."""
    t = values.reshape(-1, GROUP)
    symbols, escaped = _triple_symbols(t)
    lengths = huffman.code_lengths(np.bincount(symbols, minlength=ESCAPE + 1))  # 28: whole bytes of nibbles
    _, codes = huffman.encode(symbols, lengths)
    return huffman.pack_lengths(lengths) + pack_ints(t[escaped], escapes) + codes


def pack_runs(values):
    """The triples of ``values`` (a vertex's x, y, z) as the runs of all-zero triples before
    each other triple, Rice coded, and those triples as an integer block of their own.

    A Huffman code spends at least a bit on every triple, and sparse residuals are mostly zero
    triples: at Draco 8-bit's psnr 82 % of the elastic cow's vertices have none to send, and its
    vertex residuals took 19.3 KB as triples against 14.2 KB of order-0 entropy; the same
    layers as runs, 16.5 KB. Layout: the count m of nonzero triples (varint), their integer
    block (Huffman triples at most), then the runs' :func:`rice.encode` to the block's end
    (before format version 14: u32 m, the runs' u32 length and code, then the triples).

    None when over half the triples are nonzero (Huffman triples then cost less). The nonzero
    triples are never tried with LZMA, which seldom wins on them: its calls are the encoder's
    largest cost."""
    t = values.reshape(-1, GROUP)
    kept, runs = _runs_of(values)
    if 2 * len(kept) > len(t):
        return None
    return (varint.encode([len(kept)]) + pack_ints(t[kept], {RICE, TRIPLES}, escapes={RICE})
            + rice.encode(runs, rice.best_k(runs)[0]))


def _unpack_huffman(blob, count, what, version):
    if count % GROUP:
        raise OwvError(f"{what} chunk has a Huffman block of triples for {count} values")
    r = Reader(blob, what)
    lengths = huffman.unpack_lengths(r.take((ESCAPE + 2) // 2))
    if version >= _COMPACT_BLOCKS:  # the escapes' block first, decoded once the codes say how many
        escapes = Reader(r.block(), what)
        bit_count, codes = None, r.take(len(blob) - r.offset)
    else:
        (bit_count,) = r.unpack("<I")
        codes, escapes = r.take((bit_count + 7) // 8), r
    try:
        symbols = huffman.decode(codes, bit_count, count // GROUP, lengths)
    except ValueError as error:
        raise OwvError(f"{what} chunk: {error}") from None
    t = _symbol_triples(symbols)
    escaped = symbols == ESCAPE
    t[escaped] = unpack_ints(escapes, GROUP * int(escaped.sum()), version, PLAIN_KINDS).reshape(-1, GROUP)
    if r.offset != len(blob) or escapes.offset != len(escapes.data):
        raise OwvError(f"{what} chunk has bytes after a Huffman block's escaped triples")
    return t.ravel()


def _unpack_runs(blob, count, what, version):
    if count % GROUP:
        raise OwvError(f"{what} chunk has a block of runs for {count} values")
    r = Reader(blob, what)
    triples = count // GROUP
    compact = version >= _COMPACT_BLOCKS
    kept = r.varint() if compact else r.unpack("<I")[0]
    if kept > triples:
        raise OwvError(f"{what} chunk has a block of {kept} runs for {triples} triples")
    if compact:
        nonzero = unpack_ints(r, GROUP * kept, version, PLAIN_KINDS | {TRIPLES})
    try:
        runs = rice.decode(r.take(len(blob) - r.offset) if compact else r.blob(), kept, compact)
    except ValueError as error:
        raise OwvError(f"{what} chunk: {error}") from None
    ends = _run_ends(runs, triples, what)
    if not compact:
        nonzero = unpack_ints(r, GROUP * kept, version, PLAIN_KINDS | {TRIPLES})
    if r.offset != len(blob):
        raise OwvError(f"{what} chunk has {len(blob) - r.offset} bytes after a block of runs")
    return _place_triples(nonzero, ends, triples)


def _run_ends(runs, triples, what):
    """Where the triples after ``runs`` (j,) of zero triples lie, or OwvError past ``triples``."""
    if len(runs) and runs.max() >= triples:
        raise OwvError(f"{what} chunk has a run past its {triples} triples")
    ends = np.cumsum(runs.astype(np.int64) + 1) - 1
    if len(runs) and ends[-1] >= triples:
        raise OwvError(f"{what} chunk has runs past its {triples} triples")
    return ends


def _place_triples(nonzero, ends, triples):
    t = np.zeros((triples, GROUP), dtype=np.int64)
    t[ends] = nonzero.reshape(-1, GROUP)
    return t.ravel()


def _unpack_learned(blob, count, what, version, learned):
    if count % GROUP:
        raise OwvError(f"{what} chunk has a learned block of runs for {count} values")
    r = Reader(blob, what)
    triples = count // GROUP
    kept = r.varint()
    if kept > triples:
        raise OwvError(f"{what} chunk has a block of {kept} runs for {triples} triples")
    escaped_triples, escaped_runs = Reader(r.block(), what), Reader(r.block(), what)
    triple_codes = r.take(r.varint())
    run_lengths, triple_lengths = learned.lengths()
    try:
        symbols = huffman.decode(triple_codes, None, kept, triple_lengths)
        runs = huffman.decode(r.take(len(blob) - r.offset), None, kept, run_lengths)
    except ValueError as error:
        raise OwvError(f"{what} chunk: {error}") from None
    nonzero = _symbol_triples(symbols)
    escaped = symbols == ESCAPE
    nonzero[escaped] = unpack_ints(escaped_triples, GROUP * int(escaped.sum()), version,
                                   PLAIN_KINDS).reshape(-1, GROUP)
    long = runs == LEARNED_RUN_CAP
    extra = unpack_ints(escaped_runs, int(long.sum()), version, PLAIN_KINDS)
    if escaped_triples.offset != len(escaped_triples.data) or escaped_runs.offset != len(escaped_runs.data):
        raise OwvError(f"{what} chunk has bytes after a learned block's escapes")
    if (extra < 0).any() or not nonzero.any(axis=1).all():
        raise OwvError(f"{what} chunk has a learned block with a negative run or a zero triple")
    runs[long] += extra
    return _place_triples(nonzero, _run_ends(runs, triples, what), triples)


def _unpack_by_activity(blob, count, what, activity):
    classes = activity.classes(count // GROUP) if count % GROUP == 0 else None
    if classes is None:
        raise OwvError(f"{what} chunk has a block by activity for {count} values, which its group's "
                       "earlier layers do not class")
    ks = np.frombuffer(blob, dtype=np.uint8, count=min(len(blob), ACTIVITY_CLASSES)).astype(np.int64)
    if len(ks) < ACTIVITY_CLASSES or ks.max() > rice.MAX_K:
        raise OwvError(f"{what} chunk has a block by activity without {ACTIVITY_CLASSES} Rice parameters "
                       f"of at most {rice.MAX_K}")
    try:
        return varint.unzigzag(rice.decode_widths(blob[ACTIVITY_CLASSES:], np.repeat(ks[classes], GROUP)))
    except ValueError as error:
        raise OwvError(f"{what} chunk: {error}") from None


def unpack_ints(reader, count, version=owv_stream.VERSION, kinds=None, learned=None, last=False, activity=None):
    """Inverse of :func:`pack_ints` for ``count`` values in a block of a stream of format
    ``version``, of one of ``kinds`` (None: all that version knows) or, with ``learned``, in
    its codes, or, with ``activity``, in Rice codes by its classes; ``last``: the block runs to the end of
    ``reader``'s payload."""
    (width,) = reader.unpack("<B")
    allowed = block_kinds(version) if kinds is None else kinds
    if (width not in allowed and not (width == LEARNED_RUNS and learned is not None)
            and not (width == BY_ACTIVITY and activity is not None)):
        raise OwvError(f"{reader.what} chunk has an integer block of unknown kind {width}")
    compact = version >= _COMPACT_BLOCKS
    if last:
        blob = reader.take(len(reader.data) - reader.offset)
    else:
        blob = reader.take(reader.varint()) if compact else reader.blob()
    if width == TRIPLES:
        return _unpack_huffman(blob, count, reader.what, version)
    if width == RUNS:
        return _unpack_runs(blob, count, reader.what, version)
    if width == LEARNED_RUNS:
        return _unpack_learned(blob, count, reader.what, version, learned)
    if width == BY_ACTIVITY:
        return _unpack_by_activity(blob, count, reader.what, activity)
    try:
        if width == RICE:
            return varint.unzigzag(rice.decode(blob, count, compact))
        raw = varint.unpack(blob, width * count)
    except ValueError as error:
        raise OwvError(f"{reader.what} chunk: {error}") from None
    if len(raw) != width * count:
        raise OwvError(f"{reader.what} chunk holds {len(raw) // width} values, expected {count}")
    return np.frombuffer(raw, dtype=f"<i{width}").astype(np.int64)
