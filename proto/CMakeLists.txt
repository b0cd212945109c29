# groomlight.v1 protos and the generated library land with the service (issue 7).
