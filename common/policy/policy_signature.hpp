// Signed policy files (Ed25519, OpenSSL's libcrypto): activesense-api signs the exact bytes of
// every policy file it serves, and a robot acts only on a file whose detached signature, FILE.sig,
// verifies against the public key its operator copied to it. The signature covers the exact
// bytes, and so the experiment id and policy version inside them: a validly signed file cannot be
// passed off as another experiment's or another version's (the reader compares them).
//
// FILE.sig is one line of text (README "Signed policies"):
//   activesense-policy-signature 1 ed25519 KEY_ID SHA256 SIGNATURE
// KEY_ID: 16 hex digits, the start of the sha256 of the raw 32-byte public key (names the key in
// messages); SHA256: 64 hex digits of the policy bytes; SIGNATURE: 128 hex digits, the Ed25519
// signature of the policy bytes themselves (so `openssl pkeyutl -verify -rawin` checks it too).
// The sha256 lets a reader tell a pair caught between its two renames (read again) from a
// signature that does not verify (refused).
//
// Keys are PEM files: the private key PKCS#8 ("BEGIN PRIVATE KEY", mode 0600), the public key
// SubjectPublicKeyInfo ("BEGIN PUBLIC KEY"). Keys are immutable values; every function is safe
// to call from several threads at once (OpenSSL 3 keys are shared read-only).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "policy/policy_file.hpp"
#include "status/result.hpp"

namespace activesense {

inline constexpr const char* kSignatureTag = "activesense-policy-signature";
inline constexpr int kSignatureFormatVersion = 1;
// A signature line is 16 + 1 + 64 + 1 + 128 characters and its prefix; a longer .sig is no
// signature and is not read beyond this.
inline constexpr std::size_t kMaxSignatureFileBytes = 1024;

// The public half: what a robot holds.
class PolicyPublicKey {
 public:
  // The raw 32 bytes of an Ed25519 public key.
  static Result<PolicyPublicKey> from_raw(std::string_view raw);
  // A PEM "BEGIN PUBLIC KEY" file; a private key, another algorithm, garbage, an empty or a huge
  // file: an error naming the path and what is wrong.
  static Result<PolicyPublicKey> read_pem_file(const std::string& path);
  const std::string& raw() const { return raw_; }
  const std::string& key_id() const { return key_id_; }
  std::string pem() const;

 private:
  std::string raw_, key_id_;
};

// The private half: what the API holds.
class PolicySigningKey {
 public:
  // A new key from the operating system's generator.
  static PolicySigningKey generate();
  // The 32-byte Ed25519 seed (tests and fuzzers use fixed ones).
  static Result<PolicySigningKey> from_seed(std::string_view seed);
  static Result<PolicySigningKey> read_pem_file(const std::string& path);
  // The key at `path`, or a new one written there with mode 0600 (its directory must exist) when
  // there is no file; an existing file that is not a private Ed25519 key is an error, never
  // replaced.
  static Result<PolicySigningKey> load_or_make(const std::string& path);
  const PolicyPublicKey& public_key() const { return public_; }
  std::string pem() const;
  // The FILE.sig line (without its newline) for these policy bytes.
  std::string signature_line(std::string_view policy_bytes) const;

 private:
  std::string seed_;
  PolicyPublicKey public_;
};

// The policy bytes checked against a signature line (surrounding whitespace ignored): the line
// well-formed, for these bytes (sha256), by this key (key id), and the signature verified; then
// the bytes parsed as a policy file. `where` prefixes the messages (a path, "the API's answer").
Result<PolicyFile> verify_signed_policy(std::string_view policy_bytes,
                                        std::string_view signature_line, const PolicyPublicKey& key,
                                        const std::string& where);

inline std::string signature_path(const std::string& policy_path) { return policy_path + ".sig"; }

// FILE and FILE.sig read and verified with `key`. The two are replaced by two renames (FILE.sig
// last, see `policy pull`): when FILE.sig names other bytes than FILE holds, both are read again,
// a few times over about 100 ms, before the pair is refused as inconsistent. Missing or
// unreadable files, a bad signature, a signature of another key: an error saying which.
Result<PolicyFile> read_signed_policy_file(const std::string& path, const PolicyPublicKey& key);

// The same, with the exact bytes of FILE that verified: what a caller hashes (the API's ETag) or
// passes on is then what was checked, not a second read of a FILE replaced in between.
struct SignedPolicyBytes {
  PolicyFile policy;
  std::string bytes;
};
Result<SignedPolicyBytes> read_signed_policy_bytes(const std::string& path,
                                                   const PolicyPublicKey& key);

// Lower-case hex of bytes, two digits a byte: the signature line's spelling (the API's token ids
// and experiment ids use it too).
std::string hex_of(std::string_view bytes);

}  // namespace activesense
