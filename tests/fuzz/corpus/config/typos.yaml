mode: lidar
mode: lio
sensors:
  lidar:
    model: VLP-16
    port: "2368"
    prot: 1
threads: {cpus: 1, estimator: {cpus: {a: 1}}}
logging: {latency_csv: /nonexistent/x.csv}
