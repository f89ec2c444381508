# A sweep as a Kubernetes Indexed Job: one pod per row, each running
#   launch sweep SWEEP --index $JOB_COMPLETION_INDEX --out OUT
# (launch reads JOB_COMPLETION_INDEX itself; Kubernetes sets it in every
# pod of an Indexed Job). A row already complete is skipped, so a job
# restarted on the same volume resumes.
#
#   launch sweep networks/sweep-ecms.toml --list     # checks every row; completions = N
#   kubectl apply -f contrib/kubernetes/sweep-job.yaml
#   kubectl wait --for=condition=complete job/hev-sweep-ecms --timeout=1h
#   # then collect on any pod (or host) that mounts the volume:
#   launch sweep collect /data/out/sweep-ecms
#
# The image holds the workspace's release build (target/release: launch and
# every unit binary) and its networks/ and vehicles/ at /opt/hev; the
# volume `hev-sweeps` (ReadWriteMany) is where every pod writes its run.
apiVersion: batch/v1
kind: Job
metadata:
  name: hev-sweep-ecms
spec:
  completionMode: Indexed
  completions: 32          # the sweep's runs (launch sweep ... --list)
  parallelism: 8           # pods at a time
  backoffLimitPerIndex: 1  # a failed row is retried once; the others go on
  maxFailedIndexes: 32
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: run
          image: registry.example.com/hev-rig:latest   # your build of the workspace
          workingDir: /opt/hev
          command: ["target/release/launch", "sweep", "networks/sweep-ecms.toml", "--out", "/data/out/sweep-ecms"]
          resources:
            requests: { cpu: "1", memory: 1Gi }
            limits: { cpu: "1", memory: 2Gi }
          volumeMounts:
            - { name: out, mountPath: /data/out }
      volumes:
        - name: out
          persistentVolumeClaim:
            claimName: hev-sweeps
