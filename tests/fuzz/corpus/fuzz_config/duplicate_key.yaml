camera:
  backend: replay
  dataset: ${FLYVO_DATA_DIR}/dataset
  backend: synth
