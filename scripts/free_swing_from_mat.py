#!/usr/bin/env python3
"""Build data/real/single_pendulum_free_swing.csv from dynamicslab's published MAT file.

Input: ParameterEstimation/SinglePendulum/SinglePendulumDataForParameterEstimation.mat of
GitHub dynamicslab/MultiArm-Pendulum (MIT licence, (c) 2022 dynamicslab), written by the
authors' PrepareDataForSinglePendulumParameterEstimation.m: samples 15000..70000 of the raw
free swing at 1 kHz (55 001 samples, time shifted to start at 0, velocity denoised), chopped
into 4 identification pieces (Time_id, Y_id) and 2 validation pieces (Time_vad, Y_vad) that
follow each other in time without overlap or gap.

Transformation (the whole of it): concatenate the pieces in time order, identification
pieces first, then validation pieces; write one row per sample as
    time "%.3f", theta "%.8f", theta_dot "%.6f"
under the header "time,theta,theta_dot", lines ending in "\n". Nothing is filtered,
resampled or recomputed. The script checks that the times join up (step 1 ms) before writing.

Python 3 standard library only (the MAT file is a MATLAB level-5 file, zlib-compressed
elements; only what this file uses is read: cell arrays of real double/integer matrices).
Why by hand: get-data.sh must run on a fresh clone before scripts/setup.sh has made the
virtual environment, with a bare python3; scipy.io.loadmat would otherwise do it. The output is
checked against its SHA-256, so a reader error cannot pass silently.

Usage: free_swing_from_mat.py INPUT.mat OUTPUT.csv
"""
import struct
import sys
import zlib

# MAT level-5 data types: code -> (struct format letter, size in bytes)
NUMERIC = {
    1: ("b", 1), 2: ("B", 1), 3: ("h", 2), 4: ("H", 2), 5: ("i", 4), 6: ("I", 4),
    7: ("f", 4), 9: ("d", 8), 12: ("q", 8), 13: ("Q", 8),
}
MI_MATRIX = 14
MI_COMPRESSED = 15
MX_CELL = 1
NUMERIC_CLASSES = set(range(4, 16))  # mxCHAR .. mxUINT64 (mxDOUBLE is 6)


class MatError(Exception):
    pass


def elements(buf, endian):
    """Yield (type, payload) for the data elements packed in buf."""
    pos = 0
    while pos + 8 <= len(buf):
        first, second = struct.unpack_from(endian + "II", buf, pos)
        if first >> 16:  # small data element: size and type in the first word
            typ, size = first & 0xFFFF, first >> 16
            yield typ, buf[pos + 4:pos + 4 + size]
            pos += 8
            continue
        typ, size = first, second
        payload = buf[pos + 8:pos + 8 + size]
        if len(payload) != size:
            raise MatError("truncated data element")
        yield typ, payload
        pos += 8 + size
        if typ != MI_COMPRESSED:
            pos += (-size) % 8  # uncompressed elements are padded to 8 bytes


def numbers(typ, payload, endian):
    if typ not in NUMERIC:
        raise MatError("unsupported numeric storage type %d" % typ)
    letter, width = NUMERIC[typ]
    count = len(payload) // width
    return list(struct.unpack(endian + letter * count, payload[:count * width]))


def matrix(payload, endian):
    """Decode one miMATRIX payload: returns (name, value); value is a dict for a cell
    array {'cell': [values...], 'dims': dims} or {'data': [column-major numbers], 'dims': dims}."""
    parts = list(elements(payload, endian))
    if len(parts) < 3:
        raise MatError("short matrix element")
    flags = numbers(parts[0][0], parts[0][1], endian)
    klass = flags[0] & 0xFF
    complex_ = bool(flags[0] & 0x0800)
    dims = numbers(parts[1][0], parts[1][1], endian)
    name = parts[2][1].decode("latin-1")
    rest = parts[3:]
    if klass == MX_CELL:
        cells = []
        for typ, sub in rest:
            if typ != MI_MATRIX:
                raise MatError("cell entry is not a matrix")
            cells.append(matrix(sub, endian)[1])
        return name, {"cell": cells, "dims": dims}
    if klass in NUMERIC_CLASSES and not complex_:
        if not rest:
            return name, {"data": [], "dims": dims}
        return name, {"data": [float(v) for v in numbers(rest[0][0], rest[0][1], endian)],
                      "dims": dims}
    raise MatError("unsupported MATLAB class %d (complex=%s) for %r" % (klass, complex_, name))


def load(path):
    with open(path, "rb") as f:
        raw = f.read()
    if len(raw) < 128 or not raw.startswith(b"MATLAB 5.0 MAT-file"):
        raise MatError("not a MATLAB level-5 MAT file")
    endian = "<" if raw[126:128] == b"IM" else ">"
    out = {}
    for typ, payload in elements(raw[128:], endian):
        if typ == MI_COMPRESSED:
            typ, payload = next(elements(zlib.decompress(payload), endian))
        if typ == MI_MATRIX:
            name, value = matrix(payload, endian)
            out[name] = value
    return out


def column(value):
    return value["data"]


def rows_of_2xn(value):
    """A 2 x N matrix stored column-major -> (row 1, row 2)."""
    data, dims = value["data"], value["dims"]
    if len(dims) != 2 or dims[0] != 2:
        raise MatError("expected a 2 x N matrix, got %r" % (dims,))
    return data[0::2], data[1::2]


def join(mat):
    times, thetas, rates = [], [], []
    for tkey, ykey in (("Time_id", "Y_id"), ("Time_vad", "Y_vad")):
        for tpiece, ypiece in zip(mat[tkey]["cell"], mat[ykey]["cell"]):
            t = column(tpiece)
            theta, rate = rows_of_2xn(ypiece)
            if not (len(t) == len(theta) == len(rate)):
                raise MatError("piece lengths differ in %s/%s" % (tkey, ykey))
            times += t
            thetas += theta
            rates += rate
    for a, b in zip(times, times[1:]):
        if abs((b - a) - 0.001) > 1e-6:
            raise MatError("pieces do not join in time order (step %r at t=%r)" % (b - a, a))
    return times, thetas, rates


def main(argv):
    if len(argv) != 3:
        sys.stderr.write(__doc__)
        return 2
    times, thetas, rates = join(load(argv[1]))
    with open(argv[2], "w", newline="\n") as out:
        out.write("time,theta,theta_dot\n")
        for t, th, w in zip(times, thetas, rates):
            out.write("%.3f,%.8f,%.6f\n" % (t, th, w))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main(sys.argv))
    except (MatError, OSError, KeyError, zlib.error, struct.error) as e:
        sys.stderr.write("free_swing_from_mat.py: %s: %s\n" % (type(e).__name__, e))
        sys.exit(1)
