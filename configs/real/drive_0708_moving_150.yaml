# drive_0708 as a recording that begins mid-drive, 150 s after the first GNSS epoch, while the
# car moves: the alignment starts there (auto finds the car moving and aligns in motion) and
# ignores everything before; the drive_0708 protocol's 15 s outages (30 s of GNSS between)
# start 30 s after it. The files are the whole drive's: nothing before start_s reaches the filter.
extends: drive_0708.yaml
description: drive_0708 started mid-drive at +150 s (moving), auto alignment, 15 s outages
outage_protocol: {offset_s: 180}
pipeline:
  alignment:
    params: {start_s: 1752003408.499}
