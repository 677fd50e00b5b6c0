"""Choices and setting parsers the operators, the panel and the harness share, without bpy."""

WAVELETS = (
    ("bior4.4", "CDF 9/7 (bior4.4)", "Biorthogonal 9/7-tap wavelet of JPEG 2000: the best rate for smooth surfaces (default)"),
    ("bior2.2", "CDF 5/3 (bior2.2)", "Short biorthogonal 5/3-tap wavelet: sharper features, slightly more bytes on smooth ones"),
    ("bior6.8", "Biorthogonal 6.8", "Longer, smoother biorthogonal wavelet: for very smooth, dense surfaces"),
    ("sym8", "Symlet 8", "Near-symmetric orthogonal wavelet, 16 taps"),
)


def parse_keep(text):
    """``"2,5,10,20"`` → [2.0, 5.0, 10.0, 20.0]; ValueError naming the problem."""
    try:
        values = [float(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise ValueError(f"kept percentages must be numbers like 2,5,10,20, not {text!r}") from None
    if not values or any(v <= 0 or v > 100 for v in values) or values != sorted(set(values)):
        raise ValueError(f"kept percentages must increase and lie in (0, 100], got {text!r}")
    return values
