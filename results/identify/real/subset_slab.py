"""Write results/identify/real/slab.csv from CESSIPy's ``Example02_Smartphone_Data.csv``.

The source (MIT licence, see LICENSE-CESSIPy.txt and README.md) is a smartphone's three-axis
accelerometer on a reinforced-concrete slab walked and jumped on, 25,291 samples at 425 Hz. This
keeps the span its author analyses (samples 2000 to 18384: before it the operator handles the
phone, after it the slab is nearly still), every axis, the time stamps as recorded, six
significant digits, and drops the source's empty trailing field. It fetches nothing: pass the
path of the downloaded source file.

Run: python results/identify/real/subset_slab.py PATH/TO/Example02_Smartphone_Data.csv
"""

import sys
from pathlib import Path

import numpy as np

START, STOP = 2000, 2000 + 16384

src = Path(sys.argv[1])
data = np.genfromtxt(src, delimiter=",", skip_header=1)[START:STOP, :4]
out = Path(__file__).with_name("slab.csv")
with out.open("w", encoding="utf-8") as f:
    f.write("time (s),x,y,z\n")  # accelerations in m/s2
    for row in data:
        f.write(f"{row[0]:.9g}," + ",".join(f"{v:.6g}" for v in row[1:]) + "\n")
print(f"written: {out}")
