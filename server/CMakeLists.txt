# groomlightd (the gRPC daemon) is built here once the service lands (issue 7).
