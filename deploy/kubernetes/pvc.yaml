# The data dir every replica shares: outputs, checkpoints and uploaded meshes. ReadWriteMany,
# so it needs a storage class that offers it (NFS, CephFS, EFS, Azure Files, Filestore...).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: nbflip-data
  labels: {app.kubernetes.io/name: nbflip}
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 100Gi
  # storageClassName: nfs-client
