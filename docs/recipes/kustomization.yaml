resources:
  - course-job.yaml
