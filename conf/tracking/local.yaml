# Embedded MLflow store: nothing to start. Browse with
#   mlflow ui --backend-store-uri sqlite:///results/mlflow.db
defaults:
  - tracking_schema
  - _self_

enabled: true
tracking_uri: sqlite:///${results_dir}/mlflow.db
artifact_dir: ${results_dir}/mlartifacts
