"""Independent numpy readers, to check that Blender's importers keep the file's data exactly."""

import numpy as np


def read_obj(path):
    V, F = [], []
    with open(path, encoding="utf-8", errors="replace") as handle:
        for line in handle:
            if line.startswith("v "):
                V.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("f "):
                c = [int(t.split("/")[0]) - 1 for t in line.split()[1:]]
                F.extend([c[0], c[i], c[i + 1]] for i in range(1, len(c) - 1))
    return np.array(V), np.array(F)


def read_ply(path):
    with open(path, "rb") as handle:
        header = []
        while True:
            line = handle.readline().decode("ascii").strip()
            header.append(line)
            if line == "end_header":
                break
        body = handle.read()
    n = next(int(l.split()[2]) for l in header if l.startswith("element vertex"))
    m = next(int(l.split()[2]) for l in header if l.startswith("element face"))
    props = [l.split()[2] for l in header[header.index(next(l for l in header if l.startswith("element vertex"))) + 1:]
             if l.startswith("property") and not l.startswith("property list")]
    props = props[:len(props)]
    vertex_props = []
    for l in header:
        if l.startswith("element face"):
            break
        if l.startswith("property") and not l.startswith("property list"):
            vertex_props.append(l.split()[1])
    if "binary_little_endian" in header[1]:
        width = len(vertex_props)
        V = np.frombuffer(body[:n * 4 * width], dtype="<f4").reshape(n, width)[:, :3]
        faces = np.frombuffer(body[n * 4 * width:], dtype=np.dtype([("k", "u1"), ("i", "<i4", 3)]), count=m)
        return V.astype(np.float64), faces["i"].astype(np.int64)
    rows = body.decode("ascii").split("\n")
    V = np.array([r.split()[:3] for r in rows[:n]], dtype=np.float64)
    F = np.array([r.split()[1:4] for r in rows[n:n + m]], dtype=np.int64)
    return V, F


def write_binary_stl(path, V, F):
    tris = np.asarray(V, dtype="<f4")[F]
    records = np.zeros(len(F), dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]))
    records["v"] = tris
    with open(path, "wb") as handle:
        handle.write(b"\0" * 80)
        handle.write(np.uint32(len(F)).tobytes())
        handle.write(records.tobytes())
