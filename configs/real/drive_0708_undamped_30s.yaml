# drive_0708_undamped.yaml with the second drive_0708 protocol (docs/real-data.md): 30 s outages, 60 s of GNSS between.
extends: drive_0708_undamped.yaml
description: drive_0708 undamped, 30 s outages (60 s of GNSS between)
outage_protocol: {length_s: 30, gap_s: 60}
