# The API token and the PostgreSQL URL (with its password). Replace both before applying, e.g.
#   kubectl create secret generic nbflip --from-literal=token=$(openssl rand -hex 24) \
#     --from-literal=store-url='postgresql://nbflip:PASSWORD@postgres.db.svc:5432/nbflip'
apiVersion: v1
kind: Secret
metadata:
  name: nbflip
  labels: {app.kubernetes.io/name: nbflip}
type: Opaque
stringData:
  token: replace-with-a-long-random-token
  store-url: postgresql://nbflip:replace-me@postgres:5432/nbflip
