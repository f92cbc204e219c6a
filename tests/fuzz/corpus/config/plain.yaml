source:
  spec: "replay:/tmp/x"
tracker:
  grab:
    grab_threshold_deg: 60
