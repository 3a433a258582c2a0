"""Helpers of the io tests: small synthetic recordings written on the fly."""

from __future__ import annotations

import numpy as np

MS_HEADER = (
    "#\tstartTime:1574562518218\n"
    "#\tSiteID:5dd3d7732a57a34356595932\tSiteName:test\tFloorId:x\tFloorName:F1\n"
    "#\tBrand:OPPO\tModel:PBCM10\tAndroidName:8.1.0\tAPILevel:27\t\n"
)


def ms_lines(n: int = 50, t0_ms: int = 1574562518356, seed: int = 0, mag_scale: float = 1.0) -> list[str]:
    """Microsoft Indoor Location body lines: n bursts of the 7 sensor types at 50 Hz, waypoints, Wi-Fi."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        t = t0_ms + 20 * i
        a = rng.normal([0.1, 0.3, 9.8], 0.2)
        g = rng.normal(0, 0.1, 3)
        m = rng.normal([-18.0, 27.0, -28.0], 0.5) * mag_scale
        b = np.array([-56.3, -90.9, -301.5]) * mag_scale
        f = lambda v: "\t".join(repr(float(np.float32(x))) for x in v)  # noqa: E731
        out.append(f"{t}\tTYPE_ACCELEROMETER\t{f(a)}\t2")
        out.append(f"{t}\tTYPE_MAGNETIC_FIELD\t{f(m)}\t3")
        out.append(f"{t}\tTYPE_GYROSCOPE\t{f(g)}\t3")
        out.append(f"{t}\tTYPE_ROTATION_VECTOR\t0.07317094\t0.027173718\t-0.28479075\t3")
        out.append(f"{t}\tTYPE_MAGNETIC_FIELD_UNCALIBRATED\t{f(m + b)}\t{f(b)}\t3")
        out.append(f"{t}\tTYPE_GYROSCOPE_UNCALIBRATED\t{f(g)}\t-0.0015563965\t-6.2561035E-4\t-1.373291E-4\t3")
        out.append(f"{t}\tTYPE_ACCELEROMETER_UNCALIBRATED\t{f(a)}\t0.0\t0.0\t0.0\t3")
        if i % 10 == 0:
            out.append(f"{t + 3}\tTYPE_WIFI\tssid\t0e:74:9c:a7:b2:e4\t-43\t5805\t{t}")
        if i % 20 == 5:
            out.append(f"{t + 1}\tTYPE_WAYPOINT\t{200.0 + i * 0.1}\t{70.0 + i * 0.2}")
    return out


def ms_text(n: int = 50, **kw) -> str:
    """A whole small Microsoft trace (header, body, end line)."""
    return MS_HEADER + "\n".join(ms_lines(n, **kw)) + "\n#\tendTime:1574562568049\n"
