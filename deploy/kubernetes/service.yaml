# One address for the farm: any replica answers for any job.
apiVersion: v1
kind: Service
metadata:
  name: nbflip
  labels: {app.kubernetes.io/name: nbflip}
spec:
  selector: {app.kubernetes.io/name: nbflip}
  ports:
    - {name: http, port: 80, targetPort: http}
