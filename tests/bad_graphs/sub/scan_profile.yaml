# a subject profile whose matrix-scan result names a pad the flexor array does not have
scan_grasp_pads: [A1, B2, E5]
scan_grasp_current: 10
