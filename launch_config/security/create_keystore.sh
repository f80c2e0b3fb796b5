#!/usr/bin/env bash
# Builds an SROS2 keystore with openssl alone, in the layout of `ros2 security create_keystore`
# and `ros2 security create_enclave`, for hosts without a ROS installation.
#
#   create_keystore.sh KEYSTORE [ENCLAVE[:full|:monitor]]...
#
# Default enclaves: /silo_dem:full /silo_dem_monitor:monitor. `full` may publish and subscribe
# every topic (what create_enclave grants without a policy); `monitor` may subscribe every
# topic and call the read-only parameter services, but not set_parameters or
# set_parameters_atomically (denied by name, and by the DENY default).
# An existing keystore CA is reused, so enclaves can be added later. Needs openssl >= 1.1.
# Environment: SROS2_DOMAINS="0 230" (the id range granted), SROS2_VALID_DAYS=3650.
set -euo pipefail

usage() {
    echo "usage: $0 KEYSTORE [ENCLAVE[:full|:monitor]]..." >&2
    exit 2
}
[ $# -ge 1 ] || usage
case "$1" in -h|--help) usage ;; esac
command -v openssl >/dev/null || { echo "$0: openssl not found" >&2; exit 1; }

keystore=$1
shift
enclaves=("$@")
[ ${#enclaves[@]} -gt 0 ] || enclaves=(/silo_dem:full /silo_dem_monitor:monitor)
read -r domain_min domain_max <<<"${SROS2_DOMAINS:-0 230}"
days=${SROS2_VALID_DAYS:-3650}

mkdir -p "$keystore"/{public,private,enclaves}
keystore=$(cd "$keystore" && pwd)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# The x509 validity and the permissions' <validity> agree (UTC, the form sros2 writes).
not_before=$(date -u +%Y-%m-%dT%H:%M:%S)
not_after=$(date -u -d "+${days} days" +%Y-%m-%dT%H:%M:%S)

# One ECDSA P-256 CA serves as identity and permissions CA, as create_keystore does.
if [ ! -f "$keystore/private/ca.key.pem" ]; then
    openssl ecparam -name prime256v1 -genkey -noout -out "$keystore/private/ca.key.pem" 2>/dev/null
    openssl req -new -x509 -sha256 -days "$days" -key "$keystore/private/ca.key.pem" \
        -subj "/CN=sros2CA" -out "$keystore/public/ca.cert.pem" \
        -addext "basicConstraints=critical,CA:TRUE"
fi
for role in identity_ca permissions_ca; do
    ln -sf ca.cert.pem "$keystore/public/$role.cert.pem"
    ln -sf ca.key.pem "$keystore/private/$role.key.pem"
done

sign() { # sign IN.xml OUT.p7s: S/MIME multipart/signed, detached, signer certificate included
    openssl smime -sign -text -in "$1" -out "$2" \
        -signer "$keystore/public/permissions_ca.cert.pem" \
        -inkey "$keystore/private/permissions_ca.key.pem"
}

domains="<domains><id_range><min>$domain_min</min><max>$domain_max</max></id_range></domains>"

# sros2's default governance: no unauthenticated participants, join access control, and
# discovery, liveliness and every topic's data encrypted.
cat >"$keystore/enclaves/governance.xml" <<XML
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      $domains
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>SIGN</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
XML
sign "$keystore/enclaves/governance.xml" "$keystore/enclaves/governance.p7s"

topics() { # topics NAME...: a <topics> element
    printf '<topics>'
    printf '<topic>%s</topic>' "$@"
    printf '</topics>'
}

rules() { # rules PROFILE: the grant's rules
    case "$1" in
        full)
            echo "<allow_rule>$domains<publish>$(topics '*')</publish><subscribe>$(topics '*')</subscribe></allow_rule>"
            ;;
        monitor)
            # rq/<service>Request is what a client writes, rr/<service>Reply what it reads.
            echo "<deny_rule>$domains<publish>$(topics 'rq/*/set_parametersRequest' 'rq/*/set_parameters_atomicallyRequest')</publish></deny_rule>"
            # rt/parameter_events: every ROS node (rclcpp's, ros2-client's) publishes its own.
            echo "<allow_rule>$domains<publish>$(topics ros_discovery_info rt/rosout rt/parameter_events \
                'rq/*/get_parametersRequest' 'rq/*/get_parameter_typesRequest' \
                'rq/*/list_parametersRequest' 'rq/*/describe_parametersRequest')</publish><subscribe>$(topics '*')</subscribe></allow_rule>"
            ;;
        *)
            echo "$0: unknown profile '$1' (expected full or monitor)" >&2
            exit 2
            ;;
    esac
}

for spec in "${enclaves[@]}"; do
    name=${spec%%:*}
    profile=full
    [ "$name" = "$spec" ] || profile=${spec#*:}
    case "$name" in
        /*) ;;
        *) echo "$0: enclave '$name' must be an absolute name such as /silo_dem" >&2; exit 2 ;;
    esac
    rules "$profile" >/dev/null
    dir="$keystore/enclaves${name}"
    mkdir -p "$dir"
    openssl ecparam -name prime256v1 -genkey -noout -out "$tmp/key.pem" 2>/dev/null
    openssl pkcs8 -topk8 -nocrypt -in "$tmp/key.pem" -out "$dir/key.pem"
    # openssl's -subj separates RDNs with '/', so the ones in the name are escaped.
    openssl req -new -sha256 -key "$dir/key.pem" -subj "/CN=${name//\//\\/}" -out "$tmp/req.csr"
    printf 'basicConstraints=CA:FALSE\nkeyUsage=critical,digitalSignature,keyAgreement\n' >"$tmp/ext.cnf"
    openssl x509 -req -sha256 -days "$days" -in "$tmp/req.csr" \
        -CA "$keystore/public/identity_ca.cert.pem" -CAkey "$keystore/private/identity_ca.key.pem" \
        -set_serial "0x$(openssl rand -hex 16)" -extfile "$tmp/ext.cnf" -out "$dir/cert.pem" 2>/dev/null
    cat >"$dir/permissions.xml" <<XML
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="$name">
      <subject_name>CN=$name</subject_name>
      <validity>
        <not_before>$not_before</not_before>
        <not_after>$not_after</not_after>
      </validity>
      $(rules "$profile")
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
XML
    sign "$dir/permissions.xml" "$dir/permissions.p7s"
    # Relative links, as create_enclave makes them, so the keystore can be moved.
    up=$(printf '%s' "$name" | sed 's#/[^/]*#../#g')
    ln -sf "${up}governance.p7s" "$dir/governance.p7s"
    ln -sf "${up}../public/identity_ca.cert.pem" "$dir/identity_ca.cert.pem"
    ln -sf "${up}../public/permissions_ca.cert.pem" "$dir/permissions_ca.cert.pem"
    echo "enclave $name ($profile): $dir"
done
