# No MLflow logging (files only).
defaults:
  - tracking_schema
  - _self_

enabled: false
tracking_uri: sqlite:///${results_dir}/mlflow.db
artifact_dir: ${results_dir}/mlartifacts
