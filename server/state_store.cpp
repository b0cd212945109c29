#include "server/state_store.h"

#include <sqlite3.h>

#include <chrono>

#include "core/base/strings.h"

namespace groomlight::server {
namespace {

// A prepared statement with typed binds and column reads; finalised on scope exit.
class Stmt {
public:
    Stmt(sqlite3* db, const char* sql) : db_(db) { rc_ = sqlite3_prepare_v2(db, sql, -1, &st_, nullptr); }
    ~Stmt() { sqlite3_finalize(st_); }
    Stmt(const Stmt&) = delete;
    Stmt& operator=(const Stmt&) = delete;
    Status ok() const {
        return rc_ == SQLITE_OK ? Status() : absl::InternalError(StrCat("sqlite prepare: ", sqlite3_errmsg(db_)));
    }
    Stmt& Bind(int i, int64_t v) {
        sqlite3_bind_int64(st_, i, v);
        return *this;
    }
    Stmt& Bind(int i, const std::string& v) {
        sqlite3_bind_text(st_, i, v.data(), int(v.size()), SQLITE_TRANSIENT);
        return *this;
    }
    Stmt& BindBlob(int i, const std::string& v) {
        sqlite3_bind_blob(st_, i, v.data(), int(v.size()), SQLITE_TRANSIENT);
        return *this;
    }
    /// SQLITE_ROW -> true, SQLITE_DONE -> false, else an error (busy past the timeout: UNAVAILABLE).
    StatusOr<bool> Step() {
        int rc = sqlite3_step(st_);
        if (rc == SQLITE_ROW) return true;
        if (rc == SQLITE_DONE) return false;
        if (rc == SQLITE_BUSY || rc == SQLITE_LOCKED) return absl::UnavailableError("job store busy; retry");
        if (rc == SQLITE_CONSTRAINT) return absl::AlreadyExistsError(StrCat("sqlite: ", sqlite3_errmsg(db_)));
        if (rc == SQLITE_FULL) return absl::ResourceExhaustedError("job store: disk full");
        return absl::InternalError(StrCat("sqlite: ", sqlite3_errmsg(db_)));
    }
    int64_t Int(int c) const { return sqlite3_column_int64(st_, c); }
    std::string Blob(int c) const {
        const void* p = sqlite3_column_blob(st_, c);
        return p ? std::string(static_cast<const char*>(p), size_t(sqlite3_column_bytes(st_, c))) : std::string();
    }

private:
    sqlite3* db_;
    sqlite3_stmt* st_ = nullptr;
    int rc_ = SQLITE_OK;
};

// BEGIN IMMEDIATE ... COMMIT, rolled back unless Commit() ran.
class Transaction {
public:
    explicit Transaction(sqlite3* db) : db_(db) {
        rc_ = sqlite3_exec(db, "BEGIN IMMEDIATE", nullptr, nullptr, nullptr);
    }
    ~Transaction() {
        if (rc_ == SQLITE_OK && !done_) sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
    }
    Status begun() const {
        return rc_ == SQLITE_OK ? Status() : absl::UnavailableError(StrCat("job store: ", sqlite3_errmsg(db_)));
    }
    Status Commit() {
        done_ = true;
        if (sqlite3_exec(db_, "COMMIT", nullptr, nullptr, nullptr) != SQLITE_OK)
            return absl::UnavailableError(StrCat("job store commit: ", sqlite3_errmsg(db_)));
        return Status();
    }

private:
    sqlite3* db_;
    int rc_;
    bool done_ = false;
};

template <typename Msg>
StatusOr<Msg> Parse(const std::string& bytes, const char* what) {
    Msg m;
    if (!m.ParseFromString(bytes)) return absl::DataLossError(StrCat("job store: a stored ", what, " does not parse"));
    return m;
}

// Every row of a one-column query of serialised messages.
template <typename Msg>
StatusOr<std::vector<Msg>> CollectRows(Stmt& st, const char* what) {
    std::vector<Msg> out;
    while (true) {
        GROOMLIGHT_ASSIGN_OR_RETURN(bool row, st.Step());
        if (!row) return out;
        GROOMLIGHT_ASSIGN_OR_RETURN(Msg m, Parse<Msg>(st.Blob(0), what));
        out.push_back(std::move(m));
    }
}

// 2: blob_grants (which principal may read which blob).
constexpr int kSchemaVersion = 2;

}  // namespace

int64_t NowUnixMs() {
    return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
        .count();
}

bool IsTerminal(v1::State s) { return s == v1::SUCCEEDED || s == v1::FAILED || s == v1::CANCELLED; }

namespace {

// A SELECT on the jobs of one owner that have not finished (IsTerminal's states, in SQL), with
// `more` (" AND ..." and its own placeholders after the owner's) appended.
std::string UnfinishedJobsSql(const char* columns, const char* more = "") {
    return StrCat("SELECT ", columns, " FROM jobs WHERE owner = ? AND state NOT IN (", int(v1::SUCCEEDED), ", ",
                  int(v1::FAILED), ", ", int(v1::CANCELLED), ")", more);
}

}  // namespace

StatusOr<int64_t> ParseJobName(const std::string& name, const std::string& field) {
    const std::string prefix = "jobs/";
    if (name.rfind(prefix, 0) != 0 || name.size() == prefix.size() || name.size() > prefix.size() + 18)
        return absl::InvalidArgumentError(StrCat(field, ": '", name, "' is not a job name (jobs/{id})"));
    int64_t id = 0;
    for (size_t i = prefix.size(); i < name.size(); ++i) {
        if (name[i] < '0' || name[i] > '9')
            return absl::InvalidArgumentError(StrCat(field, ": '", name, "' is not a job name (jobs/{id})"));
        id = id * 10 + (name[i] - '0');
    }
    return id;
}

StatusOr<std::unique_ptr<StateStore>> StateStore::Open(const std::filesystem::path& file, bool read_only) {
    sqlite3* db = nullptr;
    const int mode = read_only ? SQLITE_OPEN_READONLY : SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE;
    if (sqlite3_open_v2(file.c_str(), &db, mode | SQLITE_OPEN_FULLMUTEX, nullptr) != SQLITE_OK) {
        std::string msg = db ? sqlite3_errmsg(db) : "out of memory";
        sqlite3_close(db);
        return absl::UnavailableError(StrCat("job store '", file.string(), "': ", msg));
    }
    std::unique_ptr<StateStore> s(new StateStore(db));
    sqlite3_busy_timeout(db, 5000);
    if (read_only) return s;  // as it is: nothing is written, the schema included
    // WAL with FULL: each commit fsyncs the WAL, so a committed transition survives power loss.
    GROOMLIGHT_RETURN_IF_ERROR(s->Exec("PRAGMA journal_mode=WAL"));
    GROOMLIGHT_RETURN_IF_ERROR(s->Exec("PRAGMA synchronous=FULL"));
    GROOMLIGHT_RETURN_IF_ERROR(s->Exec("PRAGMA foreign_keys=ON"));
    {
        Stmt q(db, "PRAGMA quick_check");
        GROOMLIGHT_RETURN_IF_ERROR(q.ok());
        GROOMLIGHT_ASSIGN_OR_RETURN(bool row, q.Step());
        if (!row || q.Blob(0) != "ok")
            return absl::DataLossError(
                StrCat("job store '", file.string(), "' fails its integrity check: ", row ? q.Blob(0) : ""));
    }
    Stmt v(db, "PRAGMA user_version");
    GROOMLIGHT_RETURN_IF_ERROR(v.ok());
    GROOMLIGHT_ASSIGN_OR_RETURN(bool has, v.Step());
    int64_t version = has ? v.Int(0) : 0;
    if (version > kSchemaVersion)
        return absl::FailedPreconditionError(StrCat("job store '", file.string(), "' has schema version ", version,
                                                    ", newer than this groomlightd (", kSchemaVersion,
                                                    "): upgrade groomlightd"));
    GROOMLIGHT_RETURN_IF_ERROR(s->Exec(
        "CREATE TABLE IF NOT EXISTS captures(owner TEXT NOT NULL, name TEXT NOT NULL, capture BLOB NOT NULL,"
        " PRIMARY KEY(owner, name));"
        "CREATE TABLE IF NOT EXISTS jobs(id INTEGER PRIMARY KEY AUTOINCREMENT, owner TEXT NOT NULL, request_id TEXT,"
        " capture TEXT NOT NULL, state INTEGER NOT NULL, priority INTEGER NOT NULL, job BLOB NOT NULL,"
        " next_sequence INTEGER NOT NULL DEFAULT 1);"
        "CREATE UNIQUE INDEX IF NOT EXISTS jobs_request ON jobs(owner, request_id) WHERE request_id IS NOT NULL;"
        "CREATE TABLE IF NOT EXISTS events(job_id INTEGER NOT NULL REFERENCES jobs(id), sequence INTEGER NOT NULL,"
        " event BLOB NOT NULL, PRIMARY KEY(job_id, sequence));"
        "CREATE TABLE IF NOT EXISTS blob_grants(owner TEXT NOT NULL, hash TEXT NOT NULL, size INTEGER NOT NULL,"
        " PRIMARY KEY(owner, hash, size)) WITHOUT ROWID;"));
    if (version < 2) GROOMLIGHT_RETURN_IF_ERROR(s->GrantReferencedBlobs());
    GROOMLIGHT_RETURN_IF_ERROR(s->Exec(StrCat("PRAGMA user_version=", kSchemaVersion).c_str()));
    return s;
}

// Every blob reference in the store, with its owner, and every capture's manifest hash. The
// caller holds mu_ where other threads may write.
StatusOr<StateStore::OwnedReferences> StateStore::CollectReferences() {
    OwnedReferences refs;
    Stmt captures(db_, "SELECT capture FROM captures");
    GROOMLIGHT_RETURN_IF_ERROR(captures.ok());
    GROOMLIGHT_ASSIGN_OR_RETURN(auto capture_rows, CollectRows<v1::Capture>(captures, "capture"));
    for (const v1::Capture& c : capture_rows) {
        refs.manifests.insert(c.manifest_digest().hash());
        for (const v1::FileEntry& f : c.manifest().files())
            refs.blobs.push_back({c.owner(), {f.digest().hash(), f.digest().size_bytes()}});
    }
    Stmt jobs(db_, "SELECT job FROM jobs");
    GROOMLIGHT_RETURN_IF_ERROR(jobs.ok());
    GROOMLIGHT_ASSIGN_OR_RETURN(auto job_rows, CollectRows<v1::Job>(jobs, "job"));
    for (const v1::Job& j : job_rows)
        for (const ContentDigest& d : JobBlobs(j)) refs.blobs.push_back({j.owner(), d});
    return refs;
}

// A store from before grants: each owner gets the blobs its captures and jobs reference.
Status StateStore::GrantReferencedBlobs() {
    GROOMLIGHT_ASSIGN_OR_RETURN(OwnedReferences refs, CollectReferences());  // at open: nothing else runs
    std::lock_guard lock(mu_);
    Transaction tx(db_);
    GROOMLIGHT_RETURN_IF_ERROR(tx.begun());
    for (const auto& [owner, d] : refs.blobs) GROOMLIGHT_RETURN_IF_ERROR(InsertGrant(owner, d));
    return tx.Commit();
}

Status StateStore::InsertGrant(const std::string& owner, const ContentDigest& d) {
    Stmt st(db_, "INSERT OR IGNORE INTO blob_grants(owner, hash, size) VALUES(?, ?, ?)");
    GROOMLIGHT_RETURN_IF_ERROR(st.ok());
    st.Bind(1, owner).Bind(2, d.hash).Bind(3, d.size);
    return st.Step().status();
}

Status StateStore::GrantBlobs(const std::string& owner, const std::vector<ContentDigest>& digests) {
    std::lock_guard lock(mu_);
    Transaction tx(db_);
    GROOMLIGHT_RETURN_IF_ERROR(tx.begun());
    for (const ContentDigest& d : digests) GROOMLIGHT_RETURN_IF_ERROR(InsertGrant(owner, d));
    return tx.Commit();
}

StatusOr<bool> StateStore::HasBlobGrant(const std::string& owner, const ContentDigest& d) {
    std::lock_guard lock(mu_);
    Stmt st(db_, "SELECT 1 FROM blob_grants WHERE owner = ? AND hash = ? AND size = ?");
    GROOMLIGHT_RETURN_IF_ERROR(st.ok());
    st.Bind(1, owner).Bind(2, d.hash).Bind(3, d.size);
    return st.Step();
}

std::vector<ContentDigest> JobBlobs(const v1::Job& job) {
    std::vector<ContentDigest> out;
    for (const v1::Artifact& a : job.artifacts()) out.push_back({a.digest().hash(), a.digest().size_bytes()});
    if (job.has_latest_checkpoint())
        out.push_back({job.latest_checkpoint().digest().hash(), job.latest_checkpoint().digest().size_bytes()});
    return out;
}

StateStore::~StateStore() { sqlite3_close(db_); }

Status StateStore::Exec(const char* sql) {
    char* err = nullptr;
    if (sqlite3_exec(db_, sql, nullptr, nullptr, &err) != SQLITE_OK) {
        std::string msg = err ? err : "unknown";
        sqlite3_free(err);
        return absl::InternalError(StrCat("job store: ", msg));
    }
    return Status();
}

Status StateStore::PutCapture(const v1::Capture& c) {
    std::lock_guard lock(mu_);
    Stmt st(db_, "INSERT OR REPLACE INTO captures(owner, name, capture) VALUES(?, ?, ?)");
    GROOMLIGHT_RETURN_IF_ERROR(st.ok());
    st.Bind(1, c.owner()).Bind(2, c.name()).BindBlob(3, c.SerializeAsString());
    return st.Step().status();
}

StatusOr<v1::Capture> StateStore::GetCapture(const std::string& owner, const std::string& name) {
    std::lock_guard lock(mu_);
    Stmt st(db_, "SELECT capture FROM captures WHERE owner = ? AND name = ?");
    GROOMLIGHT_RETURN_IF_ERROR(st.ok());
    st.Bind(1, owner).Bind(2, name);
    GROOMLIGHT_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) return absl::NotFoundError(StrCat("capture '", name, "' not found"));
    return Parse<v1::Capture>(st.Blob(0), "capture");
}

StatusOr<std::vector<v1::Capture>> StateStore::ListCaptures(const std::string& owner, const std::string& after,
                                                            int limit) {
    std::lock_guard lock(mu_);
    Stmt st(db_, "SELECT capture FROM captures WHERE owner = ? AND name > ? ORDER BY name LIMIT ?");
    GROOMLIGHT_RETURN_IF_ERROR(st.ok());
    st.Bind(1, owner).Bind(2, after).Bind(3, int64_t(limit));
    return CollectRows<v1::Capture>(st, "capture");
}

Status StateStore::DeleteCapture(const std::string& owner, const std::string& name) {
    std::lock_guard lock(mu_);
    Stmt st(db_, "DELETE FROM captures WHERE owner = ? AND name = ?");
    GROOMLIGHT_RETURN_IF_ERROR(st.ok());
    st.Bind(1, owner).Bind(2, name);
    return st.Step().status();
}

Status StateStore::DeleteJob(int64_t id) {
    std::lock_guard lock(mu_);
    Transaction tx(db_);
    GROOMLIGHT_RETURN_IF_ERROR(tx.begun());
    for (const char* sql : {"DELETE FROM events WHERE job_id = ?", "DELETE FROM jobs WHERE id = ?"}) {
        Stmt st(db_, sql);
        GROOMLIGHT_RETURN_IF_ERROR(st.ok());
        st.Bind(1, id);
        GROOMLIGHT_RETURN_IF_ERROR(st.Step().status());
    }
    return tx.Commit();
}

StatusOr<int> StateStore::ActiveDependents(const std::string& owner, const std::string& job_name) {
    std::lock_guard lock(mu_);
    Stmt st(db_, UnfinishedJobsSql("job").c_str());
    GROOMLIGHT_RETURN_IF_ERROR(st.ok());
    st.Bind(1, owner);
    GROOMLIGHT_ASSIGN_OR_RETURN(auto jobs, CollectRows<v1::Job>(st, "job"));
    int n = 0;
    for (const v1::Job& j : jobs)
        for (const std::string& dep : j.spec().depends_on()) n += dep == job_name;
    return n;
}

StatusOr<StateStore::References> StateStore::ReferencedBlobs() {
    std::lock_guard lock(mu_);
    GROOMLIGHT_ASSIGN_OR_RETURN(OwnedReferences owned, CollectReferences());
    References refs;
    refs.manifests = std::move(owned.manifests);
    for (const auto& [owner, d] : owned.blobs) refs.blobs.insert(d.hash);
    return refs;
}

Status StateStore::DropGrants(const std::vector<std::string>& hashes) {
    std::lock_guard lock(mu_);
    Transaction tx(db_);
    GROOMLIGHT_RETURN_IF_ERROR(tx.begun());
    for (const std::string& h : hashes) {
        Stmt st(db_, "DELETE FROM blob_grants WHERE hash = ?");
        GROOMLIGHT_RETURN_IF_ERROR(st.ok());
        st.Bind(1, h);
        GROOMLIGHT_RETURN_IF_ERROR(st.Step().status());
    }
    return tx.Commit();
}

StatusOr<int> StateStore::ActiveJobsOnCapture(const std::string& owner, const std::string& name) {
    std::lock_guard lock(mu_);
    Stmt st(db_, UnfinishedJobsSql("COUNT(*)", " AND capture = ?").c_str());
    GROOMLIGHT_RETURN_IF_ERROR(st.ok());
    st.Bind(1, owner).Bind(2, name);
    GROOMLIGHT_ASSIGN_OR_RETURN(bool row, st.Step());
    return row ? int(st.Int(0)) : 0;
}

Status StateStore::AppendEvents(int64_t job_id, std::vector<v1::JobEvent>& events) {
    if (events.empty()) return Status();
    Stmt q(db_, "SELECT next_sequence FROM jobs WHERE id = ?");
    GROOMLIGHT_RETURN_IF_ERROR(q.ok());
    q.Bind(1, job_id);
    GROOMLIGHT_ASSIGN_OR_RETURN(bool row, q.Step());
    if (!row) return absl::NotFoundError(StrCat("jobs/", job_id, " not found"));
    int64_t seq = q.Int(0);
    for (v1::JobEvent& e : events) {
        e.set_sequence(seq++);
        if (e.time_unix_ms() == 0) e.set_time_unix_ms(NowUnixMs());
        Stmt ins(db_, "INSERT INTO events(job_id, sequence, event) VALUES(?, ?, ?)");
        GROOMLIGHT_RETURN_IF_ERROR(ins.ok());
        ins.Bind(1, job_id).Bind(2, e.sequence()).BindBlob(3, e.SerializeAsString());
        GROOMLIGHT_RETURN_IF_ERROR(ins.Step().status());
    }
    Stmt up(db_, "UPDATE jobs SET next_sequence = ? WHERE id = ?");
    GROOMLIGHT_RETURN_IF_ERROR(up.ok());
    up.Bind(1, seq).Bind(2, job_id);
    return up.Step().status();
}

StatusOr<v1::Job> StateStore::CreateJob(v1::Job job, const std::string& request_id, bool* existed) {
    std::lock_guard lock(mu_);
    *existed = false;
    if (!request_id.empty()) {
        Stmt q(db_, "SELECT job FROM jobs WHERE owner = ? AND request_id = ?");
        GROOMLIGHT_RETURN_IF_ERROR(q.ok());
        q.Bind(1, job.owner()).Bind(2, request_id);
        GROOMLIGHT_ASSIGN_OR_RETURN(bool row, q.Step());
        if (row) {
            *existed = true;
            return Parse<v1::Job>(q.Blob(0), "job");
        }
    }
    Transaction tx(db_);
    GROOMLIGHT_RETURN_IF_ERROR(tx.begun());
    Stmt ins(db_, "INSERT INTO jobs(owner, request_id, capture, state, priority, job) VALUES(?, ?, ?, ?, ?, ?)");
    GROOMLIGHT_RETURN_IF_ERROR(ins.ok());
    ins.Bind(1, job.owner());
    if (!request_id.empty()) ins.Bind(2, request_id);
    ins.Bind(3, job.spec().capture())
        .Bind(4, int64_t(job.state()))
        .Bind(5, int64_t(job.spec().priority()))
        .BindBlob(6, std::string());
    GROOMLIGHT_RETURN_IF_ERROR(ins.Step().status());
    int64_t id = sqlite3_last_insert_rowid(db_);
    job.set_name(StrCat("jobs/", id));
    Stmt up(db_, "UPDATE jobs SET job = ? WHERE id = ?");
    GROOMLIGHT_RETURN_IF_ERROR(up.ok());
    up.BindBlob(1, job.SerializeAsString()).Bind(2, id);
    GROOMLIGHT_RETURN_IF_ERROR(up.Step().status());
    std::vector<v1::JobEvent> events(1);
    events[0].mutable_state_change()->set_to(job.state());
    events[0].mutable_state_change()->set_reason("created");
    GROOMLIGHT_RETURN_IF_ERROR(AppendEvents(id, events));
    GROOMLIGHT_RETURN_IF_ERROR(tx.Commit());
    return job;
}

StatusOr<v1::Job> StateStore::GetJob(int64_t id) {
    std::lock_guard lock(mu_);
    Stmt st(db_, "SELECT job FROM jobs WHERE id = ?");
    GROOMLIGHT_RETURN_IF_ERROR(st.ok());
    st.Bind(1, id);
    GROOMLIGHT_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) return absl::NotFoundError(StrCat("job 'jobs/", id, "' not found"));
    return Parse<v1::Job>(st.Blob(0), "job");
}

Status StateStore::UpdateJob(const v1::Job& job, std::vector<v1::JobEvent> events) {
    GROOMLIGHT_ASSIGN_OR_RETURN(int64_t id, ParseJobName(job.name(), "job"));
    std::lock_guard lock(mu_);
    Transaction tx(db_);
    GROOMLIGHT_RETURN_IF_ERROR(tx.begun());
    Stmt up(db_, "UPDATE jobs SET state = ?, priority = ?, job = ? WHERE id = ?");
    GROOMLIGHT_RETURN_IF_ERROR(up.ok());
    up.Bind(1, int64_t(job.state()))
        .Bind(2, int64_t(job.spec().priority()))
        .BindBlob(3, job.SerializeAsString())
        .Bind(4, id);
    GROOMLIGHT_RETURN_IF_ERROR(up.Step().status());
    GROOMLIGHT_RETURN_IF_ERROR(AppendEvents(id, events));
    return tx.Commit();
}

StatusOr<std::vector<v1::Job>> StateStore::ListJobs(const std::string& owner, int64_t after_id, int limit,
                                                    v1::State state) {
    std::lock_guard lock(mu_);
    Stmt st(db_, "SELECT job FROM jobs WHERE owner = ? AND id > ? AND (? = 0 OR state = ?) ORDER BY id LIMIT ?");
    GROOMLIGHT_RETURN_IF_ERROR(st.ok());
    st.Bind(1, owner).Bind(2, after_id).Bind(3, int64_t(state)).Bind(4, int64_t(state)).Bind(5, int64_t(limit));
    return CollectRows<v1::Job>(st, "job");
}

StatusOr<std::vector<v1::Job>> StateStore::JobsInStates(const std::vector<v1::State>& states) {
    std::lock_guard lock(mu_);
    std::string in;
    for (v1::State s : states) in += StrCat(in.empty() ? "" : ",", int(s));
    std::string sql = StrCat("SELECT job FROM jobs WHERE state IN (", in, ") ORDER BY priority DESC, id ASC");
    Stmt st(db_, sql.c_str());
    GROOMLIGHT_RETURN_IF_ERROR(st.ok());
    return CollectRows<v1::Job>(st, "job");
}

StatusOr<std::vector<v1::JobEvent>> StateStore::EventsAfter(int64_t job_id, int64_t after, int limit) {
    std::lock_guard lock(mu_);
    Stmt st(db_, "SELECT event FROM events WHERE job_id = ? AND sequence > ? ORDER BY sequence LIMIT ?");
    GROOMLIGHT_RETURN_IF_ERROR(st.ok());
    st.Bind(1, job_id).Bind(2, after).Bind(3, int64_t(limit));
    return CollectRows<v1::JobEvent>(st, "event");
}

StatusOr<int64_t> StateStore::CountQueued(const std::string& owner) {
    std::lock_guard lock(mu_);
    Stmt st(db_, "SELECT COUNT(*) FROM jobs WHERE owner = ? AND state IN (?, ?)");
    GROOMLIGHT_RETURN_IF_ERROR(st.ok());
    st.Bind(1, owner).Bind(2, int64_t(v1::QUEUED)).Bind(3, int64_t(v1::WAITING_DEPENDENCY));
    GROOMLIGHT_ASSIGN_OR_RETURN(bool row, st.Step());
    return row ? st.Int(0) : 0;
}

}  // namespace groomlight::server
