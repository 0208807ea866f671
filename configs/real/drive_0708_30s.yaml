# drive_0708.yaml with CONTRACTS.md's second drive_0708 protocol: 30 s outages, 60 s of GNSS between.
extends: drive_0708.yaml
description: drive_0708 full setup, 30 s outages (60 s of GNSS between)
outage_protocol: {length_s: 30, gap_s: 60}
